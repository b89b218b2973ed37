# @package _global_
# The best configuration of the thesis's table 4.1: occupancy CE, semantic focal, λo = 0.1, λs = 10, LSTM.
model:
  lstm: true
loss:
  occupancy: ce
  semantic: focal
  lambda_occupancy: 0.1
  lambda_semantic: 10.0
output: outputs/mapper/best
