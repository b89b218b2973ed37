# tools/generate_episodes.py: multi-object navigation episodes (thesis 4.2.1), headless.
#   python tools/generate_episodes.py split=val num_targets=2 categories=[chair,sofa,table,bed,cabinet] num_scenes=10 episodes_per_scene=68 output=<dir>
#   quick: python tools/generate_episodes.py +experiment=episodes_small
#   parallel over scenes: python tools/generate_episodes.py -m hydra/launcher=joblib num_shards=2 shard=0,1
# Schema: mjnav.task.generate.EpisodesConfig. Default: the thesis's setup on mjnav's val houses
# (10 scenes × 68 episodes, 2 targets from the five categories = 680 episodes).
defaults:
  - generate_episodes_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  sweep:
    dir: outputs/multirun/generate_episodes
  output_subdir: null
