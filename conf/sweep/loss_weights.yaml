# @package _global_
# Figure 4.2: λs/λo ∈ {1, 10, 100, 1000}; single models over 3 seeds, one torch thread per job.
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
      loss.lambda_semantic: 1,10,100,1000
      seed: 0,1,2
