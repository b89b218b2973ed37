# tools/bench_scenes.py: scene-authoring and single-camera rendering benchmark (prints JSON).
defaults:
  - bench_scenes_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
