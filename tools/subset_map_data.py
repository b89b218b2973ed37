"""A random subset of a map-data file's windows (copied as compressed chunks), to train on a
part of a large collection:

    python tools/subset_map_data.py source=outputs/map_data/train.h5 windows=10000 \\
        output=outputs/map_data/train_10k.h5 [seed=0]
"""

from __future__ import annotations

from dataclasses import dataclass

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.datagen import bytes_per_step, subset


@dataclass
class SubsetConfig:
    source: str = "outputs/map_data/train.h5"
    output: str = "outputs/map_data/train_subset.h5"
    windows: int = 10000
    seed: int = 0


ConfigStore.instance().store(name="subset_map_data_schema", node=SubsetConfig)


def run(cfg: SubsetConfig):
    return subset(cfg.source, cfg.output, cfg.windows, cfg.seed)


@hydra.main(version_base="1.3", config_path="../conf", config_name="subset_map_data")
def main(cfg: DictConfig) -> None:
    path = run_tool(run, cfg)
    print(f"{path}: {cfg.windows} windows, {bytes_per_step(path):.0f} bytes per step")


if __name__ == "__main__":
    main()
