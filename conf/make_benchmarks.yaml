# tools/make_benchmarks.py: docs/benchmarks.md from the benchmarks' JSON records.
# Schema: mjnav.benchmarks.BenchmarksConfig (registered as make_benchmarks_schema).
defaults:
  - make_benchmarks_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
