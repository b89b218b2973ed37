# @package _global_
# Figure 4.4: LSTM off / on over 3 seeds.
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
      model.lstm: false,true
      seed: 0,1,2
