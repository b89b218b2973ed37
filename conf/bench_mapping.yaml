# tools/bench_mapping.py: mapping benchmark (prints JSON).
defaults:
  - bench_mapping_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
