"""Benchmark the simulator; prints JSON.

    MUJOCO_GL=egl python tools/bench_sim.py [steps=100] [sizes=[1,4,16,64]] [num_workers=2]

For a default generated house at 128×128 with depth + semantics: env-steps/s (one discrete
action with its physics sub-steps plus the observation) for N = 1, 4, 16, 64 and frames/s of
rendering alone; the same with RGB; N = 16 spread over 4 houses; the observations copied (the
default, arrays the caller may keep) against views of the shared buffers (``copy=False``) at
N = 16, interleaved runs; and, in the same run on the same house, the naive baseline — one ``mujoco.Renderer`` per env with its segmentation and depth
modes, stepped in a Python loop.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field

os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from hydra.core.config_store import ConfigStore  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from mjnav.cli import record_header, run_tool  # noqa: E402
from mjnav.scene.generate import GenerateConfig  # noqa: E402
from mjnav.scene.generate import run as generate  # noqa: E402
from mjnav.scene.house import HouseConfig  # noqa: E402
from mjnav.scene.loader import load_bundle  # noqa: E402
from mjnav.sim.agent import AgentConfig  # noqa: E402
from mjnav.sim.envs import SimConfig  # noqa: E402
from mjnav.sim.vector import MjNavVectorEnv  # noqa: E402
from mjnav.sim.world import World  # noqa: E402


@dataclass
class BenchSimConfig:
    steps: int = 100
    warmup_steps: int = 40
    sizes: list[int] = field(default_factory=lambda: [1, 4, 16, 64])
    num_workers: int = 2
    naive_envs: int = 16
    house_sizes: list[str] = field(default_factory=lambda: ["large", "small"])  # compared
    copy_repeats: int = 3  # interleaved copy / no-copy runs at N = 16


def _actions(rng: np.random.Generator, n: int, collided: np.ndarray | None = None) -> np.ndarray:
    """A random walk that turns away after a collision (so agents explore, not push walls)."""
    actions = rng.choice([1, 1, 1, 1, 1, 1, 2, 3], size=n)
    if collided is not None:
        actions = np.where(collided, rng.choice([2, 3], size=n), actions)
    return actions


def bench_vector(
    scenes: list[str], cfg: BenchSimConfig, modalities: list[str], copy: bool = True
) -> dict:
    workers = 0 if len(scenes) == 1 else cfg.num_workers
    env = MjNavVectorEnv(scenes, SimConfig(num_workers=workers, modalities=modalities), copy=copy)
    try:
        _, info = env.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(cfg.warmup_steps):  # also fills the renderers' culled-scene caches
            _, _, _, _, info = env.step(_actions(rng, len(scenes), info["collided"]))
        collisions = 0
        env.worker_seconds.clear()
        t0 = time.perf_counter()
        for _ in range(cfg.steps):
            _, _, _, _, info = env.step(_actions(rng, len(scenes), info["collided"].copy()))
            collisions += int(info["collided"].sum())
        step_s = time.perf_counter() - t0
        busy = [round(v / step_s, 3) for v in env.worker_seconds.values()]
        t0 = time.perf_counter()
        for _ in range(cfg.steps):
            env.render()
        render_s = time.perf_counter() - t0
    finally:
        env.close()
    n = len(scenes)
    return {
        "env_steps_per_s": round(n * cfg.steps / step_s, 1),
        "render_frames_per_s": round(n * cfg.steps / render_s, 1),
        "workers": workers,
        "collision_rate": round(collisions / (n * cfg.steps), 3),
        "worker_busy_share": busy,  # each worker's stepping time / wall time (lock-step idle)
    }


def bench_naive(scene: str, cfg: BenchSimConfig, rgb: bool) -> dict:
    """One World and one mujoco.Renderer per env, in a Python loop (a typical first version)."""
    bundle = load_bundle(scene)
    agent = AgentConfig()
    worlds, renderers = [], []
    rng = np.random.default_rng(0)
    free = np.argwhere(bundle.navigation)
    for _k in range(cfg.naive_envs):
        w = World(bundle, 1, agent)
        x, y = bundle.nav_spec.to_world(free[rng.integers(len(free))])
        w.set_pose(0, x, y, rng.uniform(-np.pi, np.pi))
        worlds.append(w)
        renderers.append(mujoco.Renderer(w.model, agent.height, agent.width))
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[2] = 1

    collided = [np.zeros(1, bool) for _ in worlds]

    def step_all():
        for k, (w, r) in enumerate(zip(worlds, renderers, strict=True)):
            collided[k] = w.step_actions(_actions(rng, 1, collided[k])).collided
            cam = w.agents[0].camera
            r.enable_segmentation_rendering()
            r.update_scene(w.data, camera=cam, scene_option=option)
            r.render()
            r.disable_segmentation_rendering()
            r.enable_depth_rendering()
            r.update_scene(w.data, camera=cam, scene_option=option)
            r.render()
            r.disable_depth_rendering()
            if rgb:
                r.update_scene(w.data, camera=cam, scene_option=option)
                r.render()

    step_all()
    t0 = time.perf_counter()
    steps = max(10, cfg.steps // 4)
    for _ in range(steps):
        step_all()
    dt = time.perf_counter() - t0
    for r in renderers:
        r.close()
    return {"env_steps_per_s": round(cfg.naive_envs * steps / dt, 1), "envs": cfg.naive_envs}


def drawn_geoms(scene: str, steps: int = 60) -> dict:
    """Geoms and triangles of a house, and the visual geoms drawn per view (culling) over a
    random walk of 16 agents."""
    env = MjNavVectorEnv([scene] * 16, SimConfig(num_workers=0))
    try:
        _, info = env.reset(seed=0)
        rng, counts = np.random.default_rng(1), []
        renderer = env.group.renderers[0]
        for _ in range(steps):
            _, _, _, _, info = env.step(_actions(rng, 16, info["collided"]))
            counts += [s.ngeom for s in renderer.scenes_for(info["pose"])]
    finally:
        env.close()
    stats = load_bundle(scene).manifest["stats"]
    return {
        "ngeom": stats["ngeom"],
        "triangles": stats["triangles"],
        "drawn_geoms_per_view": round(float(np.mean(counts)), 1),
    }


def compare_sizes(cfg: BenchSimConfig) -> dict:
    """Large against small houses in the same run: depth + semantics, N = 16 on one house."""
    out = {}
    for size in cfg.house_sizes:
        houses = generate(
            GenerateConfig(split="val", num_houses=2, progress=False, house=HouseConfig(size=size))
        )
        out[size] = {
            **drawn_geoms(str(houses[0])),
            "N=16": bench_vector([str(houses[0])] * 16, cfg, ["depth", "semantic"]),
        }
    if {"large", "small"} <= set(out):
        out["large_over_small_env_steps_per_s"] = round(
            out["large"]["N=16"]["env_steps_per_s"] / out["small"]["N=16"]["env_steps_per_s"], 3
        )
    return out


def compare_copy(house: str, cfg: BenchSimConfig) -> dict:
    """N = 16 with copied observations (the default) against views (``copy=False``), runs
    interleaved (copy, view, copy, …) so that a load elsewhere on the machine hits both."""
    out = {}
    for name, modalities in (
        ("depth_semantic", ["depth", "semantic"]),
        ("depth_semantic_rgb", ["depth", "semantic", "rgb"]),
    ):
        rates = {True: [], False: []}
        for _ in range(cfg.copy_repeats):
            for copy in (True, False):
                rates[copy].append(
                    bench_vector([house] * 16, cfg, modalities, copy)["env_steps_per_s"]
                )
        copied, views = float(np.median(rates[True])), float(np.median(rates[False]))
        out[name] = {
            "copy_env_steps_per_s": rates[True],
            "views_env_steps_per_s": rates[False],
            "copy_over_views_median": round(copied / views, 3),
        }
    return out


def run(cfg: BenchSimConfig) -> dict:
    houses = [str(p) for p in generate(GenerateConfig(split="val", num_houses=4, progress=False))]
    house = houses[0]
    stats = load_bundle(house).manifest["stats"]
    out: dict = {
        **record_header(),
        "house": {"bundle": house, **stats},
        "resolution": [128, 128],
    }
    for name, modalities in (
        ("depth_semantic", ["depth", "semantic"]),
        ("depth_semantic_rgb", ["depth", "semantic", "rgb"]),
    ):
        out[name] = {f"N={n}": bench_vector([house] * n, cfg, modalities) for n in cfg.sizes}
        out[name]["N=16_over_4_houses"] = bench_vector(
            [h for h in houses for _ in range(4)], cfg, modalities
        )
    out["observation_copy_N16"] = compare_copy(house, cfg)
    out["house_sizes"] = compare_sizes(cfg)
    out["naive_baseline"] = {
        "depth_semantic": bench_naive(house, cfg, rgb=False),
        "depth_semantic_rgb": bench_naive(house, cfg, rgb=True),
    }
    ours = out["depth_semantic"].get("N=16", {}).get("env_steps_per_s")
    if ours:
        out["speedup_vs_naive_N16"] = {
            "depth_semantic": round(
                ours / out["naive_baseline"]["depth_semantic"]["env_steps_per_s"], 2
            ),
            "depth_semantic_rgb": round(
                out["depth_semantic_rgb"]["N=16"]["env_steps_per_s"]
                / out["naive_baseline"]["depth_semantic_rgb"]["env_steps_per_s"],
                2,
            ),
        }
    return out


ConfigStore.instance().store(name="bench_sim_schema", node=BenchSimConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_sim")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
