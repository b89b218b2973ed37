# tools/bench_policy.py: policy benchmark (prints JSON).
defaults:
  - bench_policy_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
