# tools/eval_segmenter.py: segmenters scored on the same val frames, per class, paired over houses.
# Schema: mapping.segmenter_eval.SegEvalConfig.
defaults:
  - eval_segmenter_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
