"""Benchmark the ProcTHOR importer on a folder of houses; prints JSON.

    python tools/bench_import.py houses=<folder of house JSON> asset_db=<asset-database.json> [output=<dir>]

Each house is converted into ``output/<name>`` (the furniture templates' decompositions cached
after the first), timed, and checked against its file (``mjnav.importers.procthor.
check_conversion``): the share of top-level objects whose bounding-box centre lies within
10 cm of the file's position, and whether every room is reachable from every other. Houses
already converted are checked, not timed again (``overwrite=true`` converts them anew).
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import hydra
import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import record_header, run_tool
from mjnav.errors import ConfigError
from mjnav.importers.procthor import check_conversion, import_procthor
from mjnav.scene.bundle import BundleConfig


@dataclass
class BenchImportConfig:
    houses: str = "???"  # a folder of ProcTHOR house JSON files
    asset_db: str = "???"  # AI2's procthor/databases/asset-database.json
    output: str = "outputs/procthor"
    overwrite: bool = False


def run(cfg: BenchImportConfig) -> dict:
    files = sorted(Path(cfg.houses).glob("*.json"))
    if not files:
        raise ConfigError(f"houses={cfg.houses}: no .json files")
    out, rows = Path(cfg.output), {}
    for path in files:
        dest = out / path.stem
        seconds = None
        if cfg.overwrite or not (dest / "manifest.json").is_file():
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # (unmapped types: in each manifest's source)
                import_procthor(path, dest, cfg.asset_db, bundle_cfg=BundleConfig(overwrite=True))
            seconds = round(time.perf_counter() - t0, 2)
        rows[path.stem] = {"seconds": seconds, **check_conversion(path, dest)}
    timed = [r["seconds"] for r in rows.values() if r["seconds"] is not None]
    return {
        **record_header(),
        "houses": len(rows),
        "seconds_per_house": {"median": float(np.median(timed)), "max": max(timed)}
        if timed
        else None,
        "objects": sum(r["objects"] for r in rows.values()),
        "placed_within_10cm": float(
            sum(r["placed_within_10cm"] * r["objects"] for r in rows.values())
            / max(sum(r["objects"] for r in rows.values()), 1)
        ),
        "houses_with_all_rooms_connected": sum(r["rooms_connected"] for r in rows.values()),
        "per_house": rows,
    }


ConfigStore.instance().store(name="bench_import_schema", node=BenchImportConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_import")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
