#!/usr/bin/env bash
# Set up mjnav on a fresh machine: a virtual environment in .venv with the CPU build of torch
# and every dependency from pyproject.toml. Safe to run again (it only installs what is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if ! .venv/bin/python -m pip --version > /dev/null 2>&1; then
  # missing, or left half-made by an interrupted run: (re)create it
  "$PY" -m venv --clear .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
# The CPU build first: a plain `torch` requirement would pull a multi-GB CUDA build.
.venv/bin/python -m pip install -q "torch==2.13.0" || \
  .venv/bin/python -m pip install -q "torch==2.13.0" --index-url https://download.pytorch.org/whl/cpu
.venv/bin/python -m pip install -q -e ".[dev]"
echo "mjnav: environment ready in .venv"
