"""Generate a split's procedural houses as scene bundles (default output: scenes/<split>/).

    python tools/generate_houses.py split=train num_houses=100 [start=0] [output=<dir>]
    python tools/generate_houses.py -m hydra/launcher=joblib num_houses=100 num_shards=2 shard=0,1

Resumable: bundles that exist and are complete are kept. Houses are deterministic by seed; the
splits use disjoint seed ranges (train / val / test), so evaluation houses are never trained on.
"""

from __future__ import annotations

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.scene.generate import GenerateConfig, run

ConfigStore.instance().store(name="generate_houses_schema", node=GenerateConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="generate_houses")
def main(cfg: DictConfig) -> None:
    paths = run_tool(run, cfg)
    print(f"{len(paths)} bundles in {paths[0].parent}" if paths else "no bundles")


if __name__ == "__main__":
    main()
