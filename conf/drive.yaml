# tools/drive.py: drive the agent (random walk or a list of actions) and write an MP4.
#   python tools/drive.py [scene=<bundle>] [steps=200] [actions=[move_forward,turn_left,...]] [output=<file.mp4>]
defaults:
  - drive_schema
  - sim: default
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

sim:
  num_workers: 0
  modalities: [depth, semantic, rgb]
  agent:
    width: 256
    height: 256

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
