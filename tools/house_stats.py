"""How strong are the houses' priors? Class frequencies per room type and co-occurrence.

    python tools/house_stats.py split=train [input=<bundles dir>] [num_houses=100] [output=<dir>]

Reads the split's bundles (scenes/<split>/ by default) or, where there are none, generates
``num_houses`` houses in memory. Writes stats.json, stats.md and house_stats.png to ``output``.
"""

from __future__ import annotations

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.scene.stats_report import HouseStatsConfig, run

ConfigStore.instance().store(name="house_stats_schema", node=HouseStatsConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="house_stats")
def main(cfg: DictConfig) -> None:
    stats = run_tool(run, cfg)
    print(stats["report"])
    print(f"written to {cfg.output}/ (stats.json, stats.md, house_stats.png)")


if __name__ == "__main__":
    main()
