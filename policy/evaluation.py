"""The evaluation loop: B agents — maps (the L2M ensemble online, the projection alone, or the
ground truth), goal selection, the local planner, the stop decision — driving B simulator envs
through their episodes, one batched step at a time.

Simulator-agnostic (``policy`` imports no simulator): ``env`` is any batched env with
``reset(options={"poses": …})`` / ``step(actions)`` returning observation dicts of arrays
(depth, semantic, rgb, gps, compass) and an ``info`` with the true ``pose`` and ``collided``; each
episode's ``tracker`` has ``step(action, pose) -> done``, ``reached``, ``fail(reason)`` and
``result()`` (mjnav's :class:`~mjnav.task.tracker.EpisodeTracker`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from mapping.online import OnlineMapper
from mapping.projection import OCCUPIED
from policy.agent import STOP, AgentConfig, GridFrame, MultiObjectAgent

METHODS = ("l2m", "frontier", "oracle")


@dataclass
class Slot:
    """One env's episode: what its agent gets to know."""

    tracker: object
    targets: list[int]  # category ids
    names: dict[int, str]  # category id → name, as the tracker reports reached targets
    start_pose: np.ndarray  # (x, y, yaw) world
    frame: GridFrame  # the global map's grid
    own_stop: bool
    oracle_mu: np.ndarray | None = None  # (C, H, W) ground-truth one-hot, method=oracle
    oracle_free: np.ndarray | None = None  # (H, W) bool on ``oracle_free_frame``
    oracle_free_frame: GridFrame | None = None  # None: ``frame``
    oracle_free_inflated: bool = False  # oracle_free already holds where the agent's centre fits
    oracle_map_free: np.ndarray | None = None  # (H, W) free space on ``frame`` (the stop check)
    record: bool = False  # keep per-step views for a video


@dataclass
class LoopConfig:
    stuck_collisions: int = 40  # this many collided steps in a row: failed, "stuck"
    no_path_steps: int = 60  # this many steps without a path or goal in a row: failed, "no_path"
    stuck_window: int = 100  # moved less than ``stuck_distance_m`` over this many steps: "stuck"
    stuck_distance_m: float = 0.5
    occupied_threshold: float = 0.5  # map cells at least this likely occupied are not free


@dataclass
class Timing:
    """Seconds spent per part of the loop, summed over steps."""

    sim: float = 0.0
    mapping: float = 0.0
    planning: float = 0.0
    steps: int = 0
    env_steps: int = 0


def pose_from_gps(start: np.ndarray, gps: np.ndarray, compass: np.ndarray) -> np.ndarray:
    """World poses (N, 3) from GPS (forward, left of the start) and compass (heading change)."""
    c, s = np.cos(start[:, 2]), np.sin(start[:, 2])
    x = start[:, 0] + c * gps[:, 0] - s * gps[:, 1]
    y = start[:, 1] + s * gps[:, 0] + c * gps[:, 1]
    return np.stack([x, y, start[:, 2] + compass[:, 0]], 1)


def map_views(
    slot: Slot,
    mapper: OnlineMapper | None,
    i: int,
    method: str,
    cfg: LoopConfig,
    sigma: bool = True,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray | None]:
    """(μ (C, H, W), σ (C, H, W) (None unless ``sigma``), free (H, W), unknown (H, W) or None)
    for agent ``i``."""
    if method == "oracle":
        mu = slot.oracle_mu
        return mu, np.zeros_like(mu), slot.oracle_free, None
    gm = mapper.maps[i]
    mu = gm.semantic[0].numpy()
    sigma = gm.uncertainty[0].clamp(min=0).sqrt().numpy() if sigma else None
    free = (gm.occupancy[0, OCCUPIED] < cfg.occupied_threshold).numpy()
    unknown = (~gm.observed[0]).numpy()
    return mu, sigma, free, unknown


def run_slots(
    env,
    slots: list[Slot],
    agent_cfg: AgentConfig,
    mapper: OnlineMapper | None,
    method: str,
    cfg: LoopConfig,
    on_step: Callable[[int, Slot, MultiObjectAgent, dict], None] | None = None,
    progress: Callable[[], None] | None = None,
    timing: Timing | None = None,
) -> list[dict]:
    """Run ``slots`` (one per env of ``env``) to their ends; returns their results in order."""
    if method not in METHODS:
        raise ValueError(f"method={method!r}: use one of {', '.join(METHODS)}")
    if method != "oracle" and mapper is None:
        raise ValueError(f"method={method} needs a mapper")
    timing = timing or Timing()
    n = len(slots)
    starts = np.stack([s.start_pose for s in slots])
    t0 = time.perf_counter()
    obs, info = env.reset(options={"poses": starts})
    timing.sim += time.perf_counter() - t0
    agents = []
    for i, s in enumerate(slots):
        if mapper is not None:
            mapper.reset(i, tuple(s.frame.origin), s.frame.shape)
        free0 = s.oracle_free if method == "oracle" else np.ones(s.frame.shape, bool)
        free_frame = s.oracle_free_frame if method == "oracle" and s.oracle_free_frame else s.frame
        strategy = "frontier" if method == "frontier" else agent_cfg.strategy
        planner = replace(agent_cfg.planner, cell_m=free_frame.cell_m)
        if method == "oracle" and s.oracle_free_inflated:
            planner = replace(planner, agent_radius_m=0.0)
        # every other setting of the user's config reaches the agent as it was given
        a_cfg = replace(agent_cfg, planner=planner, strategy=strategy)
        agents.append(MultiObjectAgent(list(s.targets), s.frame, free0, free_frame, a_cfg))
        if method == "oracle":
            agents[-1].map_free = s.oracle_map_free
    results: list[dict | None] = [None] * n
    active = list(range(n))
    collided = np.zeros(n, bool)
    bumps, lost = np.zeros(n, int), np.zeros(n, int)
    trail: list[list[np.ndarray]] = [[] for _ in range(n)]
    while active:
        pose = pose_from_gps(starts, np.asarray(obs["gps"]), np.asarray(obs["compass"]))
        if mapper is not None:
            t0 = time.perf_counter()
            rgb = obs.get("rgb")  # only the running envs: finished ones need no segmentation
            labels = mapper.labels(None if rgb is None else rgb[active], obs["semantic"][active])
            mapper.step(active, obs["depth"][active], labels, pose[active])
            timing.mapping += time.perf_counter() - t0
        t0 = time.perf_counter()
        actions = np.full(n, STOP, dtype=np.int64)
        for i in active:
            need_sigma = agents[i].will_plan or (on_step is not None and slots[i].record)
            mu, sigma, free, unknown = map_views(slots[i], mapper, i, method, cfg, need_sigma)
            if method != "oracle":
                agents[i].update_free(free)
            agents[i].failure = None
            actions[i] = agents[i].act(
                pose[i], mu, sigma, bool(collided[i]), slots[i].own_stop, unknown
            )
            if on_step is not None and slots[i].record:
                on_step(
                    i,
                    slots[i],
                    agents[i],
                    {"pose": pose[i], "mu": mu, "sigma": sigma, "free": free},
                )
        timing.planning += time.perf_counter() - t0
        t0 = time.perf_counter()
        obs, _, _, _, info = env.step(actions)
        timing.sim += time.perf_counter() - t0
        timing.steps += 1
        timing.env_steps += len(active)
        collided = np.asarray(info["collided"], bool).copy()
        still = []
        for i in active:
            tr = slots[i].tracker
            before = len(tr.reached)
            done = tr.step(int(actions[i]), np.array(info["pose"][i]))
            for name in tr.reached[before:]:
                cat = next(c for c, nm in slots[i].names.items() if nm == name)
                agents[i].target_reached(cat)
            bumps[i] = bumps[i] + 1 if collided[i] else 0
            lost[i] = lost[i] + 1 if agents[i].failure else 0
            if not done and bumps[i] >= cfg.stuck_collisions:
                tr.fail("stuck")
                done = True
            trail[i].append(np.array(info["pose"][i][:2]))
            if len(trail[i]) > cfg.stuck_window:
                trail[i].pop(0)
                recent = np.stack(trail[i])
                if (
                    not done
                    and np.linalg.norm(recent - recent[-1], axis=1).max() < cfg.stuck_distance_m
                ):
                    tr.fail("stuck")
                    done = True
            if not done and lost[i] >= cfg.no_path_steps:
                tr.fail(agents[i].failure)
                done = True
            if done:
                results[i] = tr.result()
                if progress is not None:
                    progress()
            else:
                still.append(i)
        active = still
    return results


def load_ensemble_checked(folder: str, expect_model: dict | None = None):
    """The ensemble of ``folder`` (member*.pt). Refuses members whose stored model configs differ
    from each other or from ``expect_model`` (the keys given), naming the file and the field."""
    from pathlib import Path

    from mapping.checkpoint import load_checkpoint
    from mapping.evaluate import load_ensemble

    paths = sorted(Path(folder).glob("member*.pt"))
    if not paths:
        raise FileNotFoundError(f"no member*.pt in {folder}; train with tools/train_mapper.py")
    first = None
    for p in paths:
        stored = load_checkpoint(p)["config"].get("model", {})
        want = expect_model or first or {}
        diff = {k: (stored.get(k), v) for k, v in want.items() if stored.get(k) != v}
        if diff:
            raise ValueError(
                f"{p} does not match the model config: "
                + ", ".join(f"{k} is {a}, expected {b}" for k, (a, b) in diff.items())
            )
        first = first or stored
    try:
        return load_ensemble(folder)
    except RuntimeError as e:  # weights of another architecture
        raise ValueError(f"{folder}: a checkpoint does not fit its model config ({e})") from None
