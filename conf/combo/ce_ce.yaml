# @package _global_
loss:
  occupancy: ce
  semantic: ce
