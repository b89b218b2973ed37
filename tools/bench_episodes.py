"""Benchmark episode generation and geodesics; prints JSON.

    python tools/bench_episodes.py [num_scenes=10] [episodes_per_scene=68]

Episodes generated per second for the default val set (the thesis's protocol: 10 scenes × 68
episodes, 2 of the five target categories), cold (fresh output folder, houses already
generated); on a default house, the time of one geodesic field, of building the route graph, and
of one exact shortest route through N = 1 … 4 categories.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass

import hydra
import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import record_header, run_tool
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate_houses
from mjnav.scene.loader import load_bundle
from mjnav.task.episode import load_episodes
from mjnav.task.generate import EpisodesConfig
from mjnav.task.generate import run as generate_episodes
from mjnav.task.geodesic import geodesic_field
from mjnav.task.goals import SceneGoals


@dataclass
class BenchEpisodesConfig:
    num_scenes: int = 10
    episodes_per_scene: int = 68
    repeats: int = 20


def run(cfg: BenchEpisodesConfig) -> dict:
    houses = generate_houses(GenerateConfig(split="val", num_houses=cfg.num_scenes, progress=False))
    bundle = load_bundle(houses[0])
    goals = SceneGoals.from_bundle(bundle)
    target = next(iter(goals.instances.values()))[0]
    t0 = time.perf_counter()
    for _ in range(cfg.repeats):
        geodesic_field(goals.main_component, target.cells, bundle.nav_spec.cell_m)
    field_s = (time.perf_counter() - t0) / cfg.repeats
    routes = _route_timing(goals, cfg.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        ecfg = EpisodesConfig(
            num_scenes=cfg.num_scenes,
            episodes_per_scene=cfg.episodes_per_scene,
            output=tmp,
            progress=False,
        )
        t0 = time.perf_counter()
        path = generate_episodes(ecfg)
        total_s = time.perf_counter() - t0
        episodes = load_episodes(path)
        summary = json.loads((path.parent / "summary.json").read_text())
    lengths = np.array([e.info["geodesic_distance"] for e in episodes])
    return {
        **record_header(),
        "geodesic_field": {
            "grid": list(bundle.navigation.shape),
            "cell_m": bundle.nav_spec.cell_m,
            "seconds": round(field_s, 4),
        },
        "route": routes,
        "episode_generation": {
            "scenes": cfg.num_scenes,
            "episodes": len(episodes),
            "seconds": round(total_s, 2),
            "episodes_per_s": round(len(episodes) / total_s, 1),
            "skipped_scene_combinations": sum(
                len(s["missing"]) + len(s["unreachable_start"]) for s in summary["scenes"].values()
            ),
            "shortest_route_m": {
                "median": round(float(np.median(lengths)), 2),
                "p10": round(float(np.percentile(lengths, 10)), 2),
                "p90": round(float(np.percentile(lengths, 90)), 2),
            },
        },
    }


def _route_timing(goals: SceneGoals, repeats: int) -> dict:
    """Graph build and exact-route times (s) on one house, from random starts."""
    t0 = time.perf_counter()
    graph = goals.graph  # built on first use
    out = {"graph_nodes": graph.num_nodes, "graph_build_s": round(time.perf_counter() - t0, 4)}
    rng = np.random.default_rng(0)
    cats = sorted(goals.categories)
    for n in range(1, min(4, len(cats)) + 1):
        starts = graph.cells[rng.integers(graph.num_nodes, size=repeats)]
        combos = [list(rng.choice(cats, n, replace=False)) for _ in range(repeats)]
        t0 = time.perf_counter()
        for s, c in zip(starts, combos, strict=True):
            goals.route(int(s), c)
        out[f"route_n{n}_s"] = round((time.perf_counter() - t0) / repeats, 4)
    return out


ConfigStore.instance().store(name="bench_episodes_schema", node=BenchEpisodesConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_episodes")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
