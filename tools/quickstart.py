"""The default job: generate mjnav's default val houses (cached) and render every room.

    python tools/quickstart.py [houses.num_houses=2] [views_per_room=2] [output=outputs/quickstart]

Writes, per house, <name>_views.png (RGB | depth | semantics for each view) and
<name>_topdown.png (the ground-truth semantic grid with the cameras), and prints the folder.
"""

from __future__ import annotations

import time

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.quickstart import QuickstartConfig, run

ConfigStore.instance().store(name="quickstart_schema", node=QuickstartConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="quickstart")
def main(cfg: DictConfig) -> None:
    t0 = time.perf_counter()
    out = run_tool(run, cfg)
    files = sorted(p.name for p in out.iterdir())
    print(f"done in {time.perf_counter() - t0:.1f} s; {len(files)} images in {out.resolve()}")
    for name in files:
        print(f"  {name}")


if __name__ == "__main__":
    main()
