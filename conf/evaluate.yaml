# tools/evaluate.py: multi-object navigation evaluation (thesis 4.2.3, table 4.3).
#   python tools/evaluate.py                               # the main job: 20 episodes × 2 stop modes
#   python tools/evaluate.py method=frontier output=outputs/eval/frontier
#   python tools/evaluate.py method=oracle output=outputs/eval/oracle
#   python tools/evaluate.py +experiment=full             # the thesis-sized protocol (680 episodes)
#   python tools/evaluate.py -m shard=0,1 num_shards=2     # shards in parallel (joblib launcher)
# Schema: tools/evaluate.py EvaluateConfig.
# The main job (README) lets the ensemble predict once per 10-step window (the schema's 1 is the
# thesis's every step; on the same 200 episodes k = 10 and k = 1 are compared in docs/policy.md)
predict_every: 10

defaults:
  - evaluate_schema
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
    dir: outputs/multirun/evaluate
  output_subdir: null
