"""The evaluation engine: many episodes in flight over several houses, one batched map update
per step for all of them, refilled as episodes end.

Simulator-agnostic (``policy`` imports no simulator): ``make_env(scenes)`` returns any batched
env with ``reset(options={"indices": …, "poses": …})`` / ``step(actions)`` returning observation
dicts of arrays (depth, semantic, rgb, gps, compass), an ``info`` with the true ``pose`` and
``collided``, and the camera intrinsics ``K``; each job's ``tracker`` has
``step(action, pose) -> done``, ``reached``, ``fail(reason)`` and ``result()`` (mjnav's
:class:`~mjnav.task.tracker.EpisodeTracker`). Where the maps come from is a
:class:`~policy.maps.MapSource`.

Schedules:
- ``mixed`` (default): up to ``in_flight`` episodes run at once, from as many houses as it takes.
  A house's env is opened with as many agents as it has episodes left (up to the free room);
  an agent whose episode ends starts the house's next episode in its place; an env whose agents
  are all done is closed, and the free room opens the next house — or another env of a house
  with episodes still waiting. Every step, the map source updates
  all running agents in one call (one segmenter and one ensemble batch).
- ``per_house``: mjnav's earlier loop — the episodes of one house in chunks of ``in_flight``,
  each chunk run to its end before the next (kept to measure against, and for debugging).

Each agent's episode is independent of the others in flight (own maps, own planner, own
tracker): the same jobs give the same per-episode results under either schedule.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mjnav.categories import CATEGORY_ID
from mjnav.geometry import STOP
from policy.agent import AgentConfig, MultiObjectAgent
from policy.maps import HouseTruth, MapSource

SCHEDULES = ("mixed", "per_house")


@dataclass
class LoopConfig:
    stuck_collisions: int = 40  # this many collided steps in a row: failed, "stuck"
    no_path_steps: int = 60  # this many steps without a path or goal in a row: failed, "no_path"
    stuck_window: int = 100  # moved less than ``stuck_distance_m`` over this many steps: "stuck"
    stuck_distance_m: float = 0.5
    in_flight: int = 16  # episodes run at once (mixed schedule), or per chunk (per_house)
    schedule: str = "mixed"  # mixed | per_house (see policy.engine)

    def validate(self) -> None:
        if self.schedule not in SCHEDULES:
            raise ValueError(f"loop.schedule={self.schedule!r}: use one of {', '.join(SCHEDULES)}")
        if self.in_flight < 1:
            raise ValueError(f"loop.in_flight={self.in_flight} must be >= 1")


@dataclass
class Job:
    """One episode in one stop mode: what its agent gets to know, and its tracker."""

    key: tuple[str, bool]  # (episode_id, oracle_stop)
    scene: str  # what ``make_env`` gets for this episode's house
    tracker: object
    targets: list[int]  # category ids
    names: dict[int, str]  # category id → name, as the tracker reports reached targets
    start_pose: np.ndarray  # (x, y, yaw) world
    own_stop: bool
    truth: HouseTruth  # the house's grids (the map frame; the oracle's map; the videos' truth)
    record: bool = False  # keep per-step views for a video

    @classmethod
    def from_episode(
        cls, episode, oracle_stop: bool, scene: str, tracker, truth: HouseTruth, **kw
    ) -> Job:
        """The job of a habitat-like episode (``episode_id``, ``object_categories``,
        ``start_position``, ``start_yaw``) in one stop mode."""
        cats = list(episode.object_categories)
        return cls(
            key=(episode.episode_id, oracle_stop),
            scene=scene,
            tracker=tracker,
            targets=[CATEGORY_ID[c] for c in cats],
            names={CATEGORY_ID[c]: c for c in cats},
            start_pose=np.array([*episode.start_position[:2], episode.start_yaw]),
            own_stop=not oracle_stop,
            truth=truth,
            **kw,
        )


@dataclass
class Timing:
    """Seconds spent per part of the loop, summed over steps."""

    sim: float = 0.0
    mapping: float = 0.0
    planning: float = 0.0
    steps: int = 0
    env_steps: int = 0
    in_flight: list[int] = field(default_factory=list)  # running agents per step

    def summary(self, wall_s: float) -> dict:
        flight = np.asarray(self.in_flight or [0])
        return {
            "wall_s": wall_s,
            "env_steps": self.env_steps,
            "env_steps_per_s": self.env_steps / wall_s if wall_s > 0 else 0.0,
            "share": {k: getattr(self, k) / wall_s for k in ("sim", "mapping", "planning")}
            if wall_s > 0
            else {},
            "in_flight_mean": float(flight.mean()),
        }


def pose_from_gps(start: np.ndarray, gps: np.ndarray, compass: np.ndarray) -> np.ndarray:
    """World poses (N, 3) from GPS (forward, left of the start) and compass (heading change)."""
    c, s = np.cos(start[:, 2]), np.sin(start[:, 2])
    x = start[:, 0] + c * gps[:, 0] - s * gps[:, 1]
    y = start[:, 1] + s * gps[:, 0] + c * gps[:, 1]
    return np.stack([x, y, start[:, 2] + compass[:, 0]], 1)


class _Episode:
    """A running job: its agent and the loop's failure bookkeeping."""

    def __init__(self, job: Job, agent: MultiObjectAgent, cfg: LoopConfig):
        self.job, self.agent = job, agent
        self.collided = False
        self.bumps = self.lost = 0
        self.trail: deque[np.ndarray] = deque(maxlen=cfg.stuck_window)  # the latest positions
        self.moves = 0
        self.category = {name: cat for cat, name in job.names.items()}


class _House:
    """One house's env and the agents in it (rows of the map source: ``ids``)."""

    def __init__(self, env, ids: list[int], queue: deque[Job]):
        self.env, self.ids, self.queue = env, ids, queue
        self.running: dict[int, _Episode] = {}  # local env index → episode
        self.obs: dict | None = None


class Engine:
    """Runs jobs to their ends (see the module docstring)."""

    def __init__(
        self,
        make_env: Callable[[list[str]], object],
        source: MapSource,
        agent_cfg: AgentConfig,
        cfg: LoopConfig,
        on_result: Callable[[Job, dict], None] | None = None,
        on_step: Callable[[int, Job, MultiObjectAgent, dict], None] | None = None,
        timing: Timing | None = None,
    ):
        cfg.validate()
        agent_cfg.goals.validate()
        self.make_env, self.source, self.agent_cfg, self.cfg = make_env, source, agent_cfg, cfg
        self.on_result, self.on_step = on_result, on_step
        self.timing = timing or Timing()
        # the map source's rows: a house keeps its rows while open (its finished agents idle)
        self.capacity = cfg.in_flight if cfg.schedule == "per_house" else 2 * cfg.in_flight
        self._free_ids = list(range(self.capacity))
        self._opened_source = False

    # -- houses --------------------------------------------------------------------------------
    def _running(self, houses: list[_House]) -> int:
        return sum(len(h.running) for h in houses)

    def _open(self, scene: str, queue: deque[Job], n: int) -> _House:
        t0 = time.perf_counter()
        env = self.make_env([scene] * n)
        if not self._opened_source:
            self.source.open(self.capacity, np.asarray(env.K))
            self._opened_source = True
        ids = [self._free_ids.pop(0) for _ in range(n)]
        house = _House(env, ids, queue)
        jobs = [queue.popleft() for _ in range(n)]
        house.obs, _ = env.reset(options={"poses": np.stack([j.start_pose for j in jobs])})
        self.timing.sim += time.perf_counter() - t0
        for local, job in enumerate(jobs):
            self._start(house, local, job)
        return house

    def _start(self, house: _House, local: int, job: Job) -> None:
        gid = house.ids[local]
        self.source.reset(gid, job.truth)
        # every setting of the user's config reaches the agent as it was given
        agent = self.source.agent(list(job.targets), job.truth, self.agent_cfg)
        house.running[local] = _Episode(job, agent, self.cfg)

    def _close(self, house: _House) -> None:
        t0 = time.perf_counter()
        house.env.close()
        self.timing.sim += time.perf_counter() - t0
        self._free_ids = sorted(self._free_ids + house.ids)

    def _fill(self, houses: list[_House], pending: deque[tuple[str, deque[Job]]]) -> None:
        """Open houses while there is room (mixed) or none is open (per_house)."""
        per_house = self.cfg.schedule == "per_house"
        while pending and not pending[0][1]:  # houses whose episodes have all started
            pending.popleft()
        while pending:
            scene, queue = pending[0]
            room = self.cfg.in_flight - self._running(houses)
            if per_house:
                if houses:
                    return
                n = min(len(queue), self.cfg.in_flight)
            else:
                n = min(len(queue), room, len(self._free_ids))
                # a house opened with a sliver of the room would run its episodes one by one
                if n < min(len(queue), max(1, self.cfg.in_flight // 4)):
                    return
            # the house's agents take the rest of its queue as they finish; while it has
            # episodes left it stays first in line, so room freed later (other houses done)
            # opens another env of it rather than leaving the room empty
            houses.append(self._open(scene, queue, n))
            if not queue:
                pending.popleft()
            if per_house:  # its next chunk opens when this one is done
                return

    # -- the loop ------------------------------------------------------------------------------
    def run(self, jobs: list[Job]) -> list[dict]:
        """Run ``jobs`` to their ends; their results, in the order of ``jobs``."""
        by_scene: dict[str, deque[Job]] = {}
        for job in jobs:
            by_scene.setdefault(job.scene, deque()).append(job)
        pending = deque(by_scene.items())
        results: dict[tuple[str, bool], dict] = {}
        houses: list[_House] = []
        self._fill(houses, pending)
        while houses:
            self._step(houses, results)
            for house in [h for h in houses if not h.running]:
                self._close(house)
                houses.remove(house)
            self._fill(houses, pending)
        return [results[j.key] for j in jobs]

    def _step(self, houses: list[_House], results: dict) -> None:
        t = self.timing
        rows = [(h, local, ep) for h in houses for local, ep in h.running.items()]
        gids = [h.ids[local] for h, local, _ in rows]
        t.in_flight.append(len(rows))
        t0 = time.perf_counter()
        starts = np.stack([ep.job.start_pose for *_, ep in rows])
        obs = {
            k: np.stack([h.obs[k][local] for h, local, _ in rows])
            for k in ("depth", "semantic", "gps", "compass", *self.source.modalities)
        }
        pose = pose_from_gps(starts, obs["gps"], obs["compass"])
        self.source.step(gids, obs, pose)
        t.mapping += time.perf_counter() - t0
        t0 = time.perf_counter()
        actions = {id(h): np.full(h.env.num_envs, STOP, dtype=np.int64) for h in houses}
        for k, (h, local, ep) in enumerate(rows):
            agent, job = ep.agent, ep.job
            recording = self.on_step is not None and job.record
            view = self.source.view(gids[k], agent.will_plan or recording)
            agent.failure = None
            actions[id(h)][local] = agent.act(pose[k], view, ep.collided, job.own_stop)
            if recording:
                self.on_step(
                    gids[k],
                    job,
                    agent,
                    {"pose": pose[k], "mu": view.mu, "sigma": view.sigma, "free": agent.free},
                )
        t.planning += time.perf_counter() - t0
        t0 = time.perf_counter()
        infos = {}
        for h in houses:
            h.obs, _, _, _, infos[id(h)] = h.env.step(actions[id(h)])
        t.sim += time.perf_counter() - t0
        t.steps += 1
        t.env_steps += len(rows)
        refill: dict[int, list[tuple[int, Job]]] = {}
        for h, local, ep in rows:
            info = infos[id(h)]
            if self._advance(ep, int(actions[id(h)][local]), info, local):
                results[ep.job.key] = ep.job.tracker.result()
                if self.on_result is not None:
                    self.on_result(ep.job, results[ep.job.key])
                del h.running[local]
                if h.queue and self.cfg.schedule == "mixed":
                    refill.setdefault(id(h), []).append((local, h.queue.popleft()))
        for h in houses:  # the houses' next episodes take the finished agents' places
            if id(h) not in refill:
                continue
            pairs = refill[id(h)]
            t0 = time.perf_counter()
            h.obs, _ = h.env.reset(
                options={
                    "indices": [local for local, _ in pairs],
                    "poses": np.stack([job.start_pose for _, job in pairs]),
                }
            )
            t.sim += time.perf_counter() - t0
            for local, job in pairs:
                self._start(h, local, job)

    def _advance(self, ep: _Episode, action: int, info: dict, local: int) -> bool:
        """Feed the step to the episode's tracker and the loop's failure rules; True: it ended."""
        cfg, tr = self.cfg, ep.job.tracker
        pose = np.array(info["pose"][local])
        ep.collided = bool(info["collided"][local])
        before = len(tr.reached)
        done = tr.step(action, pose)
        for name in tr.reached[before:]:
            ep.agent.target_reached(ep.category[name])
        ep.bumps = ep.bumps + 1 if ep.collided else 0
        ep.lost = ep.lost + 1 if ep.agent.failure else 0
        if not done and ep.bumps >= cfg.stuck_collisions:
            tr.fail("stuck", "collisions")
            return True
        ep.trail.append(pose[:2])
        ep.moves += 1
        if ep.moves > cfg.stuck_window:  # a full window of positions after the first one
            recent = np.stack(ep.trail)
            if (
                not done
                and np.linalg.norm(recent - recent[-1], axis=1).max() < cfg.stuck_distance_m
            ):
                tr.fail("stuck", "no_progress")
                return True
        if not done and ep.lost >= cfg.no_path_steps:
            tr.fail(ep.agent.failure)
            return True
        return done
