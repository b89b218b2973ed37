# tools/calibrate_stop.py: precision / recall of the own-stop rule on val map windows.
#   python tools/calibrate_stop.py data=outputs/map_data/val.h5 checkpoints=weights/l2m_baseline
# Schema: policy.stop_calibration.CalibrationConfig.
defaults:
  - calibrate_stop_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
