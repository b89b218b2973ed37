# tools/make_report.py: docs/results.md from the runs' output files (see README "Reproducing").
defaults:
  - make_report_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

mappers:
  L2M baseline: outputs/mapper3/baseline/eval.json
  focal + λ + LSTM: outputs/mapper3/best/eval.json
navigation:
  focal + λ + LSTM, learned seg.: outputs/eval/l2m
  L2M baseline, learned seg.: outputs/eval/l2m_baseline
  frontier exploration (no prediction): outputs/eval/frontier
  oracle map: outputs/eval/oracle
main_navigation: focal + λ + LSTM, learned seg.
command: "see docs/results.md § Provenance and weights/README.md for the commands"

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
