# @package _global_
# Figure 4.3: loss combinations {CE/CE, CE/focal, focal/focal} (and focal/CE) over 3 seeds.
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
      loss.occupancy: ce,focal
      loss.semantic: ce,focal
      seed: 0,1,2
