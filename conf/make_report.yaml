# tools/make_report.py: docs/results.md from the runs' output files (see README "Reproducing").
defaults:
  - make_report_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

# eval.json of each shipped ensemble: tools/eval_mapper.py checkpoints=weights/<name>
#   data=outputs/data2/val.h5 segmentation=learned segmenter=weights/segmenter.pt output=<path>
mappers:
  L2M baseline: outputs/mapper_eval/l2m_baseline/eval.json
  focal + λ + LSTM: outputs/mapper_eval/l2m_best/eval.json
# the first row is the thesis's Multi-obj-L2M counterpart (L2M's model: the CE/CE baseline)
navigation:
  L2M baseline, learned seg.: outputs/eval/l2m_baseline
  focal + λ + LSTM, learned seg.: outputs/eval/l2m
  frontier exploration (no prediction): outputs/eval/frontier
  oracle map: outputs/eval/oracle
main_navigation: L2M baseline, learned seg.
command: "see docs/results.md § Provenance and weights/README.md for the commands"

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
