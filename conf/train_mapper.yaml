# tools/train_mapper.py: train the L2M ensemble (thesis table A.2).
#   python tools/train_mapper.py data=outputs/map_data/train.h5 [epochs=40] [output=<dir>]
#   python tools/train_mapper.py +experiment=best        # occupancy CE, semantic focal, λo 0.1, λs 10, LSTM
#   python tools/train_mapper.py recipe=cpu epochs=4     # L2M's Adam, larger lr, cosine (CPU budgets)
#   python tools/train_mapper.py max_minutes=60 device=cuda  # a time limit (resumable)
#   python tools/train_mapper.py -m +sweep=loss_weights  # figure 4.2 (joblib launcher, 3 seeds)
# Schema: mapping.train.TrainConfig.
defaults:
  - train_mapper_schema
  - mapping: default
  - recipe: l2m
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  callbacks:
    sweep_summary:  # a multirun's jobs.jsonl -> sweep_summary.json, which failed and why
      _target_: mjnav.cli.SweepSummary
  job:
    chdir: false
  run:
    dir: .
  sweep:
    dir: outputs/sweeps/${now:%Y%m%d-%H%M%S}
    subdir: ${hydra.job.num}
  output_subdir: null
