"""Drive the agent through a scene and write an MP4: RGB | depth | semantics | top-down path.

    python tools/drive.py [scene=<bundle dir>] [steps=200] [seed=0] [output=outputs/drive/drive.mp4]
    python tools/drive.py actions=[move_forward,move_forward,turn_left,move_forward]

Without ``scene`` it drives in the first default val house (generated if missing). The first
thing to run to see the simulator work.
"""

from __future__ import annotations

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.sim.drive import DriveConfig, run

ConfigStore.instance().store(name="drive_schema", node=DriveConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="drive")
def main(cfg: DictConfig) -> None:
    out = run_tool(run, cfg)
    print(f"video written to {out.resolve()}")


if __name__ == "__main__":
    main()
