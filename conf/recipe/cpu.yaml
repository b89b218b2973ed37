# @package _global_
# For a few thousand optimiser steps on a CPU (docs/mapping.md): L2M's Adam (β1 = 0.5) at a
# larger peak lr, linear warm-up then a cosine decay to 0 over the run's epochs.
lr: 1.0e-3
betas: [0.5, 0.999]
schedule: cosine
warmup_steps: 100
batch_size: 12
