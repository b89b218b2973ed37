# tools/evaluate.py: multi-object navigation evaluation (thesis 4.2.3, table 4.3).
#   python tools/evaluate.py                               # shipped ensemble, 8 episodes × 2 stop modes
#   python tools/evaluate.py method=frontier output=outputs/eval/frontier
#   python tools/evaluate.py method=oracle output=outputs/eval/oracle
#   python tools/evaluate.py +experiment=full             # the thesis-sized protocol (680 episodes)
#   python tools/evaluate.py -m shard=0,1 num_shards=2     # shards in parallel (joblib launcher)
# Schema: tools/evaluate.py EvaluateConfig.
defaults:
  - evaluate_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  sweep:
    dir: outputs/multirun/evaluate
  output_subdir: null
