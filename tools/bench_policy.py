"""Benchmark the policy on this CPU; prints JSON.

    python tools/bench_policy.py [house=scenes/val/val_00000] [eval_episodes=4] [threads=2]

Goal selection (eq. 3.3) per re-plan for k ∈ {1, 3, 5} and N ∈ {2, 3} on a real house's map
(ground-truth μ, random σ), the local planner per step and per goal change, and whole-agent
env-steps/s in evaluation (L2M ensemble + planner + simulator on the default episodes) with the
share of the time spent in simulation, mapping and planning.
"""

from __future__ import annotations

import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import evaluate as evaluate_tool  # tools/evaluate.py, beside this file
import hydra
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.categories import CATEGORY_ID, NUM_CATEGORIES, TARGET_CATEGORIES
from mjnav.cli import machine_info, run_tool
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate_houses
from mjnav.scene.loader import load_bundle
from policy.goals import GoalConfig, select_path
from policy.planner import LocalPlanner, PlannerConfig, reachable_goal


@dataclass
class BenchPolicyConfig:
    house: str = ""  # a bundle; empty: the first default val house
    repeats: int = 10
    eval_episodes: int = 4  # episodes (× 2 stop modes) of the whole-agent measurement; 0: skip
    checkpoints: str = "weights/l2m_best"
    segmenter: str = "weights/segmenter.pt"
    threads: int = 2


def _time(fn, repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def run(cfg: BenchPolicyConfig) -> dict:
    torch.set_num_threads(cfg.threads)
    house = (
        Path(cfg.house)
        if cfg.house
        else generate_houses(GenerateConfig(split="val", num_houses=1, progress=False))[0]
    )
    bundle = load_bundle(house)
    sem = bundle.semantic
    mu = np.eye(NUM_CATEGORIES, dtype=np.float32)[sem].transpose(2, 0, 1)
    sigma = np.random.default_rng(0).uniform(0, 0.3, mu.shape).astype(np.float32)
    free = sem == CATEGORY_ID["free-space"]
    start = tuple(int(v) for v in np.argwhere(free)[len(np.argwhere(free)) // 2])
    out: dict = {"machine": machine_info(), "threads": cfg.threads, "map_cells": list(sem.shape)}
    goal_select = {}
    for n in (2, 3):
        targets = [CATEGORY_ID[c] for c in TARGET_CATEGORIES[:n]]
        for k in (1, 3, 5):
            g = GoalConfig(k=k)
            goal_select[f"N{n}_k{k}"] = round(
                1e3
                * _time(lambda g=g, t=targets: select_path(start, mu, sigma, t, g), cfg.repeats),
                3,
            )
    out["goal_selection_ms_per_replan"] = goal_select
    pc = PlannerConfig()
    far = tuple(int(v) for v in np.argwhere(free)[-1])
    planner = LocalPlanner(pc)

    def new_goal():
        goal = reachable_goal(free, start, far, pc)
        planner.set_goal(free, goal)

    out["planner_ms_per_goal"] = round(1e3 * _time(new_goal, cfg.repeats), 3)
    out["planner_ms_per_step"] = round(
        1e3 * _time(lambda: planner.act(start, 0.0, False), cfg.repeats * 10), 4
    )
    if cfg.eval_episodes:
        for method in ("l2m", "oracle"):
            with tempfile.TemporaryDirectory() as tmp:
                ecfg = evaluate_tool.EvaluateConfig(
                    method=method,
                    checkpoints=cfg.checkpoints,
                    segmenter=cfg.segmenter,
                    num_episodes=cfg.eval_episodes,
                    videos=0,
                    output=tmp,
                    progress=False,
                    threads=cfg.threads,
                )
                res = evaluate_tool.run(ecfg)
                out[f"evaluation_{method}"] = json.loads((res / "timing.json").read_text())
    return out


ConfigStore.instance().store(name="bench_policy_schema", node=BenchPolicyConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_policy")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
