# tools/compare_maps.py: two ensembles evaluated on the same map windows, paired by house (prints JSON).
defaults:
  - compare_maps_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
