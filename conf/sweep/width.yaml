# @package _global_
# Capacity (issue 17; not a thesis figure): the UNets' base width 4 / 8 / 16 over 3 seeds, single
# models, the same data and number of optimiser steps (the budget is the caller's: S in
# docs/mapping.md). Width 64 is L2M's full model (conf/mapping/full_width.yaml, GPU).
defaults:
  - override /hydra/launcher: joblib
ensemble: 1
num_threads: 1
output: ${hydra:sweep.dir}/${hydra:sweep.subdir}
hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      model.width: 4,8,16
      seed: 0,1,2
