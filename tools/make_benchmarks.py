"""Write docs/benchmarks.md from the benchmarks' JSON records (``runs/bench``, ``runs/procthor``
by default): each record's numbers with the commit and the machine it names.

    python tools/make_benchmarks.py [records=[runs/bench,<file.json>]] [output=docs/benchmarks.md]

Schema: :class:`mjnav.benchmarks.BenchmarksConfig` (conf/make_benchmarks.yaml).
"""

from __future__ import annotations

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.benchmarks import BenchmarksConfig, run
from mjnav.cli import run_tool

ConfigStore.instance().store(name="make_benchmarks_schema", node=BenchmarksConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="make_benchmarks")
def main(cfg: DictConfig) -> None:
    print(run_tool(run, cfg))


if __name__ == "__main__":
    main()
