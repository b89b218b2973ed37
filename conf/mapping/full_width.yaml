# @package _global_
# L2M's full width (~5 M parameters per UNet): for GPUs.
defaults:
  - default
model:
  width: 64
