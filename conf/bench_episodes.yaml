# tools/bench_episodes.py: episode-generation benchmark (prints JSON).
defaults:
  - bench_episodes_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
