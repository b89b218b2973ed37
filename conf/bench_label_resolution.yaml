# tools/bench_label_resolution.py: what a segmenter's input size costs each class (prints JSON).
defaults:
  - bench_label_resolution_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
