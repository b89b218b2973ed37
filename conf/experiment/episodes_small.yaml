# @package _global_
# A quick run: 2 val houses, 10 episodes each.
num_scenes: 2
episodes_per_scene: 10
output: scenes/episodes/val_n2_small
