# @package _global_
# The thesis-sized evaluation protocol (section 4.2.3): all 680 episodes of the default val set
# (10 houses × 68, every pair of the 5 targets), both stop modes. For bigger machines or clusters:
#   python tools/evaluate.py +experiment=full -m shard='range(8)' num_shards=8 hydra/launcher=submitit_slurm
per_combination: 0
num_episodes: 0
loop:
  in_flight: 16
output: outputs/eval/full
