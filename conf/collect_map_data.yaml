# tools/collect_map_data.py: windows of agent steps with ground-truth crops, to HDF5 (resumable).
#   python tools/collect_map_data.py split=train num_houses=40 windows_per_house=50 output=outputs/map_data/train.h5
#   python tools/collect_map_data.py split=val num_houses=10 output=outputs/map_data/val.h5
# Schema: mjnav.datagen.CollectConfig.
defaults:
  - collect_map_data_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
