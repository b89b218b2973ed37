# @package _global_
# L2M's optimiser (its train_options: Adam, β = (0.5, 0.999)) with the thesis's table A.2:
# lr 2e-4 decayed ×0.99 per epoch, batch 12, 40 epochs. The default recipe.
lr: 2.0e-4
betas: [0.5, 0.999]
schedule: exponential
lr_decay: 0.99
batch_size: 12
