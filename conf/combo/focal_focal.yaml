# @package _global_
loss:
  occupancy: focal
  semantic: focal
