# tools/plot_training.py: learning curves of training runs.
defaults:
  - plot_training_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
