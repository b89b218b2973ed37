# tools/generate_houses.py: procedural houses of a split → scene bundles (resumable).
#   python tools/generate_houses.py split=train num_houses=100 [start=0] [output=<dir>]
#   parallel: python tools/generate_houses.py -m hydra/launcher=joblib split=train num_houses=100 num_shards=2 shard=0,1
# Schema: mjnav.scene.generate.GenerateConfig (registered as generate_houses_schema).
defaults:
  - generate_houses_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

split: train
num_houses: 10
house:
  rules:
    body:  # furniture keeps room for the body the bundle is made for: set bundle.body.* only
      radius_m: ${bundle.body.radius_m}
      height_m: ${bundle.body.height_m}
      success_distance_m: ${bundle.body.success_distance_m}

hydra:
  job:
    chdir: false
  run:
    dir: .
  sweep:
    dir: outputs/multirun/generate_houses
  output_subdir: null
