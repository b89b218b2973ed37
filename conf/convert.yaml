# tools/convert.py: a mesh, a glTF scene or a room scan → a scene bundle.
#   python tools/convert.py input=<file> output=<bundle dir> [category=<name>] [unit_scale=<float>] [up_axis=y|z]
# Schema: mjnav.importers.convert.ConvertConfig (registered as convert_schema).
defaults:
  - convert_schema
  - _self_
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

input: ???
output: ???

hydra:
  job:
    chdir: false  # relative input/output paths resolve from the caller's folder
  run:
    dir: .  # nothing is written there: no .hydra/ folder, no log file
  output_subdir: null
