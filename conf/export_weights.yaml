# tools/export_weights.py: slim float16 copies of checkpoints for shipping.
defaults:
  - export_weights_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
