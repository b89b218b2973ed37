# tools/house_stats.py: class frequencies per room type and co-occurrence over a split.
#   python tools/house_stats.py split=train [input=<bundles dir>] [num_houses=100] [output=<dir>]
# Schema: mjnav.scene.stats_report.HouseStatsConfig.
defaults:
  - house_stats_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
