"""Collect map-prediction training data (L2M's protocol by default: random windows cut from
shortest paths to object goals, several agents per house), stored as windows of steps in HDF5.

    python tools/collect_map_data.py split=train num_houses=300 windows_per_house=100 \\
        output=outputs/map_data/train.h5 [rgb=true] [sim.agent.turn_deg=30] [sampling=walk]
    # sharded (side by side or on several machines sharing the folder), then merged:
    python tools/collect_map_data.py ... shard=0 num_shards=2 &  python tools/collect_map_data.py ... shard=1 num_shards=2
    python tools/collect_map_data.py ...        # the same command without shard= merges

Resumable: houses already in the file (or in its .parts folder) are skipped. Prints the disk
use per step.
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
    if path.is_dir():  # a shard: its houses' parts; a run without shard= merges them
        print(
            f"shard {cfg.shard} of {cfg.num_shards}: parts in {path}; merge with the same command without shard="
        )
    else:
        print(f"{path}: {bytes_per_step(path):.0f} bytes per step")


if __name__ == "__main__":
    main()
