# tools/calibrate_stop_episodes.py: the own stop's rules replayed on logged episodes.
#   python tools/calibrate_stop_episodes.py "logs=[outputs/stop_log/seed1]" write=<file>.stop.json
# Schema: policy.stop_replay.EpisodeCalibrationConfig.
defaults:
  - calibrate_stop_episodes_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
