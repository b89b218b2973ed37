# tools/train_segmenter.py: the RGB segmentation network for segmentation=learned.
# Schema: mapping.segmenter.SegmenterConfig.
defaults:
  - train_segmenter_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
hydra:
  job:
    chdir: false
  run:
    dir: .
  sweep:
    dir: outputs/sweeps/${now:%Y%m%d-%H%M%S}
    subdir: ${hydra.job.num}
  output_subdir: null
