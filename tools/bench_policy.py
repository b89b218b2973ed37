"""Benchmark the policy on this CPU; prints JSON.

    python tools/bench_policy.py [house=scenes/val/val_00000] [eval_episodes=16] [hog=true]

Goal selection (eq. 3.3) per re-plan for k ∈ {1, 3, 5} and N ∈ {2, 3} on a real house's map
(ground-truth μ, random σ), the local planner per step and per goal change, and the whole L2M
agent's env-steps/s in evaluation (ensemble + segmenter + planner + simulator) on the same
default val episodes (each capped at ``max_steps`` steps: a throughput figure, not a result) for
each engine setting of ``settings`` — ``per_house``: the earlier loop (one house at a time,
chunks of 8 episodes, one process, torch's threads); ``batched``: ``in_flight`` episodes over
several houses, refilled, one process per core with one torch thread each; ``shared``: the
batched engine running each episode's two stop modes as one until they part (``share_prefix``)
— with the share of the time in simulation, mapping and planning. Throughput is the episodes'
steps per second (``job_steps_per_s``: a shared step counts for both of its stop modes; the same
as env-steps/s without sharing); ``max_steps=0`` runs the episodes to their own step budgets, as
the evaluation does (sharing saves less in capped episodes' place: capped, few pairs part). With ``hog`` each setting runs again beside a
CPU-bound process that takes one core (the ratio says how the run degrades when the machine is
shared).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.categories import CATEGORY_ID, NUM_CATEGORIES, TARGET_CATEGORIES
from mjnav.cli import record_header, run_tool
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate_houses
from mjnav.scene.loader import load_bundle
from mjnav.sim.envs import SimConfig
from mjnav.task.evaluation import episodes_and_scenes, simulator_parts
from mjnav.task.generate import EpisodesConfig
from mjnav.task.tracker import TaskConfig
from policy.evaluation import EvaluationConfig, Simulator, evaluate, needs_rgb
from policy.goals import GoalConfig, TravelMap, select_path
from policy.maps import source_class
from policy.planner import LocalPlanner, PlannerConfig, passable, reachable_goal


@dataclass
class BenchPolicyConfig:
    house: str = ""  # a bundle; empty: the first default val house
    repeats: int = 10
    eval_episodes: int = 16  # episodes (× 2 stop modes) of the whole-agent measurement; 0: skip
    max_steps: int = 150  # per episode, in the whole-agent measurement; 0: the task's budget
    in_flight: int = 16  # episodes in flight per process (batched)
    settings: list[str] = field(default_factory=lambda: ["per_house", "batched", "shared"])
    methods: list[str] = field(default_factory=lambda: ["l2m"])
    predict_every: list[int] = field(default_factory=lambda: [1])
    precision: list[str] = field(default_factory=lambda: ["fp32"])  # of the batched engine
    hog: bool = True  # each setting again beside a process that keeps one core busy
    checkpoints: str = EvaluationConfig.checkpoints  # the main job's models
    segmenter: str = EvaluationConfig.segmenter
    threads: int = 2  # the micro-benchmarks' torch threads


def _evaluate(cfg: EvaluationConfig, max_steps: int) -> dict:
    """The evaluation's timing on the default val episodes, each capped at ``max_steps``."""
    eps, scenes = episodes_and_scenes("", EpisodesConfig(split="val"))
    task = TaskConfig(max_steps_total=max_steps)
    sim = Simulator(**simulator_parts(SimConfig(num_workers=0), task, needs_rgb(cfg)))
    return evaluate(cfg, eps, scenes, sim)[2]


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
    sem_cell = bundle.sem_spec.cell_m
    start = tuple(int(v) for v in np.argwhere(free)[len(np.argwhere(free)) // 2])
    out: dict = {**record_header(), "threads": cfg.threads, "map_cells": list(sem.shape)}
    out["goal_selection_ms_per_replan"] = _goal_selection(cfg, start, mu, sigma, free, sem_cell)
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
        out["evaluation"] = _evaluation(cfg)
    return out


def _goal_selection(cfg, start, mu, sigma, free, sem_cell) -> dict[str, dict[str, float]]:
    """Goal selection's ms per re-plan on the house's map, for N = 2, 3 targets and k = 1, 3, 5."""
    # goal selection on the house's map: the thesis's euclidean legs (mjnav's earlier code,
    # reproduced exactly) beside geodesic legs on the planning map the L2M agent has (free space
    # shrunk by the agent's radius, passable computed per re-plan as the agent does)
    goal_select: dict[str, dict[str, float]] = {"euclidean": {}, "geodesic": {}}
    pc0 = PlannerConfig()
    for n in (2, 3):
        targets = [CATEGORY_ID[c] for c in TARGET_CATEGORIES[:n]]
        for k in (1, 3, 5):
            g = GoalConfig(k=k, legs="euclidean")
            goal_select["euclidean"][f"N{n}_k{k}"] = round(
                1e3
                * _time(lambda g=g, t=targets: select_path(start, mu, sigma, t, g), cfg.repeats),
                3,
            )
            g = GoalConfig(k=k)

            def geodesic(g=g, t=targets):
                travel = TravelMap(passable(free, pc0), sem_cell, None, free)
                return select_path(start, mu, sigma, t, g, travel)

            goal_select["geodesic"][f"N{n}_k{k}"] = round(1e3 * _time(geodesic, cfg.repeats), 3)
    return goal_select


def _spin(stop) -> None:  # the CPU hog: one core busy until told to stop
    while not stop.is_set():
        sum(range(10_000))


def _evaluation(cfg: BenchPolicyConfig) -> dict:
    """Whole-agent env-steps/s per method × setting × predict_every (× hog)."""
    mixed = dict(schedule="mixed", in_flight=cfg.in_flight)
    engines = {
        "per_house": dict(
            workers=1, threads=0, loop=dict(schedule="per_house", in_flight=8, share_prefix=False)
        ),
        "batched": dict(workers=0, threads=0, loop=dict(mixed, share_prefix=False)),
        "shared": dict(workers=0, threads=0, loop=dict(mixed, share_prefix=True)),
    }
    unknown = set(cfg.settings) - set(engines)
    if unknown:
        raise ValueError(f"settings={sorted(unknown)}: use some of {', '.join(engines)}")
    res: dict = {}
    for method in cfg.methods:
        runs = [
            (k, p, setting)
            for k in (cfg.predict_every if source_class(method).needs_ensemble else [1])
            for setting in cfg.settings
            for p in (
                cfg.precision
                if source_class(method).observes and setting != "per_house"
                else ["fp32"]
            )
        ]
        for k, precision, name in runs:
            for hog in [False, True] if cfg.hog else [False]:
                t = _timed_run(cfg, method, k, precision, engines[name], hog)
                key = f"{method}_{name}" + (f"_k{k}" if source_class(method).needs_ensemble else "")
                key += "" if precision == "fp32" else f"_{precision}"
                res[key + ("_hog" if hog else "")] = t
    _ratios(res)
    return res


def _timed_run(cfg, method: str, k: int, precision: str, engine: dict, hog: bool) -> dict:
    """One evaluation's timing (tools/evaluate.py's protocol in a temporary folder), with a
    process spinning on the other core when ``hog``."""
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    hogger = ctx.Process(target=_spin, args=(stop,), daemon=True) if hog else None
    if hogger is not None:
        hogger.start()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            ecfg = EvaluationConfig(
                method=method,
                checkpoints=cfg.checkpoints,
                segmenter=cfg.segmenter,
                per_combination=2,  # spread over the houses
                num_episodes=cfg.eval_episodes,
                predict_every=k,
                precision=precision,
                videos=0,
                output=tmp,
                progress=False,
                workers=engine["workers"],
                threads=engine["threads"],
            )
            for name_, value in engine["loop"].items():
                setattr(ecfg.loop, name_, value)
            return _evaluate(ecfg, cfg.max_steps)
    finally:
        if hogger is not None:
            stop.set()
            hogger.join()


def _ratios(res: dict) -> None:
    """Each run's slowdown under the hog, and each L2M run's speed-up over the per-house loop."""
    for key in [k for k in res if not k.endswith("_hog")]:
        if key + "_hog" in res:
            res[key]["slowdown_with_hog"] = round(
                res[key]["job_steps_per_s"] / res[key + "_hog"]["job_steps_per_s"], 2
            )
    base = res.get("l2m_per_house_k1")
    if base:
        for key, t in res.items():
            if key.startswith("l2m") and not key.endswith("_hog"):
                t["speedup_vs_per_house"] = round(t["job_steps_per_s"] / base["job_steps_per_s"], 2)


ConfigStore.instance().store(name="bench_policy_schema", node=BenchPolicyConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_policy")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
