# tools/eval_mapper.py: evaluate a trained ensemble (table 4.2 metrics, unobserved F1, AUROC).
# Schema: mapping.evaluate.EvalConfig.
defaults:
  - eval_mapper_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
