# tools/plot_sweep.py: figures 4.2-4.4 from sweep runs.
defaults:
  - plot_sweep_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
