# tools/compare_runs.py: two evaluation runs on the same episodes, paired (prints JSON).
defaults:
  - compare_runs_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
