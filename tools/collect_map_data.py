"""Collect map-prediction training data: agents driven through a split's houses along shortest
paths to random goals with exploratory turns, stored as windows of steps in HDF5.

    python tools/collect_map_data.py split=train num_houses=40 windows_per_house=50 \\
        output=outputs/map_data/train.h5 [rgb=true]

Resumable: houses already in the file are skipped. Prints the disk use per step.
"""

from __future__ import annotations

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.datagen import CollectConfig, bytes_per_step, run

ConfigStore.instance().store(name="collect_map_data_schema", node=CollectConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="collect_map_data")
def main(cfg: DictConfig) -> None:
    path = run_tool(run, cfg)
    print(f"{path}: {bytes_per_step(path):.0f} bytes per step")


if __name__ == "__main__":
    main()
