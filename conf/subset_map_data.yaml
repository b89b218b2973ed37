# tools/subset_map_data.py: a random subset of a map-data file's windows.
defaults:
  - subset_map_data_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
