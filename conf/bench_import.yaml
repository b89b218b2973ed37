# tools/bench_import.py: convert a folder of ProcTHOR houses, time and check each (JSON).
#   python tools/bench_import.py houses=<folder> asset_db=<asset-database.json>
# Schema: tools/bench_import.py BenchImportConfig.
defaults:
  - bench_import_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  job:
    chdir: false
  run:
    dir: .
  output_subdir: null
