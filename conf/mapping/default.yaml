# @package _global_
# The L2M baseline of the thesis: CE/CE, λ = 1, no LSTM, narrow width for CPUs (width 64 = L2M).
model:
  width: 8
  lstm: false
  squeeze_semantic: 8
loss:
  occupancy: ce
  semantic: ce
  gamma: 2.0
  lambda_occupancy: 1.0
  lambda_semantic: 1.0
