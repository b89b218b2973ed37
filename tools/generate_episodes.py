"""Generate multi-object navigation episodes (Habitat-like json.gz), headless and resumable.

    python tools/generate_episodes.py split=val num_targets=2 categories=[chair,sofa,table,bed,cabinet] \\
        num_scenes=10 episodes_per_scene=68 [output=<dir>]
    python tools/generate_episodes.py +experiment=episodes_small
    python tools/generate_episodes.py -m hydra/launcher=joblib num_shards=2 shard=0,1

On SLURM: ``pip install hydra-submitit-launcher`` and ``-m hydra/launcher=submitit_slurm
num_shards=10 shard='range(10)'``; each job does its scenes, the last merge has them all (rerun
without -m to merge). Writes content/<scene>.json.gz, episodes.json.gz and summary.json.
"""

from __future__ import annotations

import json

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.task.generate import EpisodesConfig, run

ConfigStore.instance().store(name="generate_episodes_schema", node=EpisodesConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="generate_episodes")
def main(cfg: DictConfig) -> None:
    path = run_tool(run, cfg)
    if path is None:
        return
    summary = json.loads((path.parent / "summary.json").read_text())
    skipped = sum(
        len(s["missing"]) + len(s["unreachable_start"]) for s in summary["scenes"].values()
    )
    print(
        f"{summary['episodes']} episodes over {summary['scenes_done']}/{summary['scenes_total']} scenes in {path}; {skipped} scene-combinations skipped (see summary.json)"
    )
    for scene, s in summary["scenes"].items():  # which, and why
        if s["missing"]:
            print(f"  {scene}: lacks a target of {', '.join(s['missing'])}")
        if s["unreachable_start"]:
            print(f"  {scene}: no start far enough from {', '.join(s['unreachable_start'])}")


if __name__ == "__main__":
    main()
