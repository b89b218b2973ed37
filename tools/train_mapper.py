"""Train the L2M mapping ensemble on map data collected by tools/collect_map_data.py.

    python tools/train_mapper.py data=outputs/map_data/train.h5 [epochs=40] [output=outputs/mapper]
    python tools/train_mapper.py +experiment=best
    python tools/train_mapper.py -m +sweep=loss_weights   (also +sweep=losses, +sweep=lstm)
    python tools/train_mapper.py data=... cache_only=true & python tools/train_mapper.py data=... cache_only=true
                                        (build the input caches first, the processes sharing the work)

Checkpoints (with their config) and metrics.jsonl go to ``output``; rerunning the same command
resumes an interrupted run. CUDA is used when present. On SLURM use Hydra's submitit launcher:
``pip install hydra-submitit-launcher`` and ``hydra/launcher=submitit_slurm``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.train import TrainConfig, run
from mjnav.cli import run_tool

ConfigStore.instance().store(name="train_mapper_schema", node=TrainConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="train_mapper")
def main(cfg: DictConfig) -> None:
    if not cfg.cache_only:  # (building caches leaves the run's folder alone)
        out = Path(cfg.output)
        out.mkdir(parents=True, exist_ok=True)
        # every command that trained into this folder, once each (members trained by several
        # processes, runs resumed with other settings); appended, so two processes starting
        # at once both keep their line
        line = "python tools/train_mapper.py " + " ".join(sys.argv[1:])
        path = out / "command.txt"
        if not path.exists() or line not in path.read_text().splitlines():
            with open(path, "a") as f:
                f.write(line + "\n")
    records = run_tool(run, cfg)
    if records is not None:  # (None: a sweep's job that failed, recorded by run_tool)
        print(json.dumps({str(k): v for k, v in records.items()}, indent=1))


if __name__ == "__main__":
    main()
