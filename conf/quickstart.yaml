# tools/quickstart.py: the default job — generate the default val houses and render their rooms.
#   python tools/quickstart.py [houses.num_houses=2] [views_per_room=2] [output=<dir>]
defaults:
  - quickstart_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
