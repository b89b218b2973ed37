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

Shared prefixes (``share_prefix``): an episode's two stop modes act alike until the own-stop
agent stops, or the oracle stop registers a target; until then they run as one agent (one env,
one map row, both trackers fed), with a second env and map row of the house held for it. Where
they part, the held env takes the running env's state (``env.copy_envs``), the held row the map
source's (``MapSource.copy``), and the own-stop agent goes on as a copy of the shared one:
each job's result is the one it gets run alone — as far as any result of the batched engine is
independent of what runs beside it (a job's env slot is its tile in the renderer's framebuffer,
where a few depth values round differently; docs/policy.md).
"""

from __future__ import annotations

import copy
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
    # episodes run at once (mixed schedule), or per chunk (per_house); a shared prefix counts
    # as one until it parts (then the two go on beside the others: up to 2× this many)
    in_flight: int = 16
    schedule: str = "mixed"  # mixed | per_house (see policy.engine)
    # an episode's two stop modes run as one agent until they part (see policy.engine); the
    # env must offer copy_envs (mjnav's does)
    share_prefix: bool = True
    # oracle-stop jobs log the own stop's evidence at every step (its statistics for each
    # remaining target, and the targets whose view points the agent stands on: the tracker's
    # ``standing_on()``) into their records as ``stop_log`` — what an episode-level stop
    # calibration replays (policy.stop_replay.replay_stop; tools/calibrate_stop_episodes.py)
    stop_log: bool = False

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
    env_steps: int = 0  # agent-steps simulated
    job_steps: int = 0  # the jobs' steps (a shared prefix's step counts for both of its jobs)
    in_flight: list[int] = field(default_factory=list)  # running agents per step
    # shared prefixes that parted, by what parted them: the own stop fired / the oracle stop
    # registered a target
    parted: dict[str, int] = field(default_factory=lambda: {"own_stop": 0, "oracle_stop": 0})

    def summary(self, wall_s: float) -> dict:
        flight = np.asarray(self.in_flight or [0])
        return {
            "wall_s": wall_s,
            "env_steps": self.env_steps,
            "env_steps_per_s": self.env_steps / wall_s if wall_s > 0 else 0.0,
            "job_steps": self.job_steps,
            "job_steps_per_s": self.job_steps / wall_s if wall_s > 0 else 0.0,
            "share": {k: getattr(self, k) / wall_s for k in ("sim", "mapping", "planning")}
            if wall_s > 0
            else {},
            "in_flight_mean": float(flight.mean()),
            "parted": dict(self.parted),
        }


def pose_from_gps(start: np.ndarray, gps: np.ndarray, compass: np.ndarray) -> np.ndarray:
    """World poses (N, 3) from GPS (forward, left of the start) and compass (heading change)."""
    c, s = np.cos(start[:, 2]), np.sin(start[:, 2])
    x = start[:, 0] + c * gps[:, 0] - s * gps[:, 1]
    y = start[:, 1] + s * gps[:, 0] + c * gps[:, 1]
    return np.stack([x, y, start[:, 2] + compass[:, 0]], 1)


@dataclass
class _Pair:
    """An episode's two stop modes, to run as one until they part (``share_prefix``)."""

    oracle: Job  # runs; the own-stop job's tracker is fed alongside
    own: Job


def _pairs(jobs: list[Job]) -> list[Job | _Pair]:
    """``jobs`` with each episode's own-stop and oracle-stop jobs of one house joined into a
    :class:`_Pair` (where both are there, neither records a video, and the oracle stop has not
    registered a target at the start already: then they part before the first step); a pair
    takes the oracle job's place in the order."""
    oracle: dict[tuple, Job] = {}
    for j in jobs:
        if not j.own_stop and not j.record and not j.tracker.reached:
            oracle.setdefault((j.scene, j.key[0]), j)
    partner: dict[int, Job] = {}  # id(oracle job) → its own-stop job
    for j in jobs:
        o = oracle.get((j.scene, j.key[0])) if j.own_stop and not j.record else None
        if (
            o is not None
            and id(o) not in partner
            and o.targets == j.targets
            and np.array_equal(o.start_pose, j.start_pose)
        ):
            partner[id(o)] = j
    joined = {id(j) for j in partner.values()}
    return [
        _Pair(j, partner[id(j)]) if id(j) in partner else j for j in jobs if id(j) not in joined
    ]


def _evidence_entry(agent: MultiObjectAgent, pose: np.ndarray, view, ep: _Episode) -> list:
    """One step of ``stop_log``: the target ids whose view points the agent stands on, and the
    own stop's statistics for each target the agent still looks for."""
    on = [ep.category[name] for name in ep.job.tracker.standing_on()]
    points, share, mu_max = agent.stop_evidence(pose, view)
    stats = [
        [int(c), int(p), round(float(s), 4), round(float(m), 4)]
        for c, p, s, m in zip(agent.remaining, points, share, mu_max, strict=True)
    ]
    return [on, stats]


def _slots(unit: Job | _Pair) -> int:
    return 2 if isinstance(unit, _Pair) else 1


class _Episode:
    """A running job: its agent and the loop's failure bookkeeping; ``partner``: the own-stop
    job of a shared prefix (its env and map row held at local index ``held``)."""

    def __init__(self, job: Job, agent: MultiObjectAgent, cfg: LoopConfig):
        self.job, self.agent = job, agent
        self.collided = False
        self.bumps = self.lost = 0
        self.trail: deque[np.ndarray] = deque(maxlen=cfg.stuck_window)  # the latest positions
        self.moves = 0
        self.category = {name: cat for cat, name in job.names.items()}
        self.partner: Job | None = None
        self.held: int | None = None
        # [[ids stood on], [[id, points, share, mu_max] per remaining target]] per step
        self.stop_log: list | None = [] if cfg.stop_log and not job.own_stop else None

    def jobs(self) -> list[Job]:
        return [self.job] + ([self.partner] if self.partner is not None else [])

    def split(self) -> _Episode:
        """The partner's episode from here on: a copy of this agent and bookkeeping."""
        job, partner = self.job, self.partner
        self.job = self.partner = None  # not copied
        try:
            other = copy.deepcopy(self)
        finally:
            self.job, self.partner = job, partner
        other.job, other.held = partner, None
        self.partner = self.held = None
        return other


class _House:
    """One house's env and the agents in it (rows of the map source: ``ids``)."""

    def __init__(self, env, ids: list[int], queue: deque):
        self.env, self.ids, self.queue = env, ids, queue
        self.running: dict[int, _Episode] = {}  # local env index → episode
        self.free: list[int] = []  # local env indices neither running nor held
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
        # the map source's rows: a house keeps its rows while open (its finished agents idle);
        # a shared prefix holds a second row for the own-stop job
        share = 2 if cfg.share_prefix else 1
        per_house = cfg.schedule == "per_house"
        self.capacity = cfg.in_flight * share if per_house else (1 + share) * cfg.in_flight
        self._free_ids = list(range(self.capacity))
        self._opened_source = False

    # -- houses --------------------------------------------------------------------------------
    def _running(self, houses: list[_House]) -> int:
        return sum(len(h.running) for h in houses)

    def _open(self, scene: str, queue: deque, units: list) -> _House:
        t0 = time.perf_counter()
        n = sum(_slots(u) for u in units)
        env = self.make_env([scene] * n)
        if not self._opened_source:
            self.source.open(self.capacity, np.asarray(env.K))
            self._opened_source = True
        ids = [self._free_ids.pop(0) for _ in range(n)]
        house = _House(env, ids, queue)
        house.free = list(range(n))
        self.timing.sim += time.perf_counter() - t0
        self._begin(house, units)
        return house

    def _begin(self, house: _House, units: list) -> None:
        """Start ``units`` (jobs, pairs) in the house's free env slots: reset them at their
        starts (a pair's held slot too), then their agents."""
        t0 = time.perf_counter()
        placed = []
        for u in units:
            local = house.free.pop(0)
            held = house.free.pop(0) if isinstance(u, _Pair) else None
            placed.append((local, held, u))
        locals_, poses = [], []
        for local, held, u in placed:
            job = u.oracle if isinstance(u, _Pair) else u
            for i in (local, held) if held is not None else (local,):
                locals_.append(i)
                poses.append(job.start_pose)
        house.obs, _ = house.env.reset(options={"indices": locals_, "poses": np.stack(poses)})
        held = [h for _, h, _ in placed if h is not None]
        if held and hasattr(house.env, "set_idle"):
            house.env.set_idle(held)  # nobody reads them until the pair parts
        self.timing.sim += time.perf_counter() - t0
        for local, held_, u in placed:
            job = u.oracle if isinstance(u, _Pair) else u
            gid = house.ids[local]
            self.source.reset(gid, job.truth)
            # every setting of the user's config reaches the agent as it was given
            agent = self.source.agent(list(job.targets), job.truth, self.agent_cfg)
            ep = _Episode(job, agent, self.cfg)
            if isinstance(u, _Pair):
                ep.partner, ep.held = u.own, held_
            house.running[local] = ep

    def _part(self, house: _House, local: int, ep: _Episode) -> _Episode:
        """The shared episode at ``local`` parts: its partner's episode starts in the held env
        slot and map row as copies of the running ones (returned)."""
        held = ep.held
        t0 = time.perf_counter()
        house.env.copy_envs([local], [held])
        # the held env's current observations are now the running one's: the same in the
        # arrays the engine holds (views of the env's buffers, or copies it made)
        for v in house.obs.values():
            v[held] = v[local]
        self.timing.sim += time.perf_counter() - t0
        t0 = time.perf_counter()
        self.source.copy(house.ids[local], house.ids[held])
        other = ep.split()
        house.running[held] = other
        self.timing.mapping += time.perf_counter() - t0
        return other

    def _close(self, house: _House) -> None:
        t0 = time.perf_counter()
        house.env.close()
        self.timing.sim += time.perf_counter() - t0
        self._free_ids = sorted(self._free_ids + house.ids)

    @staticmethod
    def _take(queue: deque, room: int, slots: int, wait: bool) -> list:
        """Units from the head of ``queue`` for ``room`` running agents and ``slots`` env slots.
        A pair that does not fit waits for a second slot when ``wait`` or others were taken,
        else runs as its two jobs."""
        units, used = [], 0
        while queue and len(units) < room and used < slots:
            u = queue[0]
            if isinstance(u, _Pair) and used + 2 > slots:
                if wait or units:
                    break
                queue.popleft()
                queue.extendleft([u.own, u.oracle])  # apart, the oracle job first
                continue
            units.append(queue.popleft())
            used += _slots(u)
        return units

    def _fill(self, houses: list[_House], pending: deque) -> None:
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
                room = self.cfg.in_flight
            else:
                # a house opened with a sliver of the room would run its episodes one by one
                n = min(len(queue), room, len(self._free_ids))
                if n < min(len(queue), max(1, self.cfg.in_flight // 4)):
                    return
            units = self._take(queue, room, len(self._free_ids), wait=False)
            if not units:
                return
            # the house's agents take the rest of its queue as they finish; while it has
            # episodes left it stays first in line, so room freed later (other houses done)
            # opens another env of it rather than leaving the room empty
            houses.append(self._open(scene, queue, units))
            if not queue:
                pending.popleft()
            if per_house:  # its next chunk opens when this one is done
                return

    # -- the loop ------------------------------------------------------------------------------
    def run(self, jobs: list[Job]) -> list[dict]:
        """Run ``jobs`` to their ends; their results, in the order of ``jobs``."""
        by_scene: dict[str, list[Job]] = {}
        for job in jobs:
            by_scene.setdefault(job.scene, []).append(job)
        pending = deque(
            (scene, deque(_pairs(js) if self.cfg.share_prefix else js))
            for scene, js in by_scene.items()
        )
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
        parted = []  # (house, local, episode, pose) of own-stop agents that stop here
        for k, (h, local, ep) in enumerate(rows):
            agent, job = ep.agent, ep.job
            recording = self.on_step is not None and job.record
            view = self.source.view(gids[k], agent.will_plan or recording)
            agent.failure = None
            if ep.partner is not None:  # a shared prefix: does the own-stop agent stop here?
                unknown = agent.look(pose[k], view)
                if agent.should_stop(pose[k], view):  # they part: it stops, the other moves on
                    held = ep.held
                    parted.append((h, held, self._part(h, local, ep), pose[k]))
                    t.parted["own_stop"] += 1
                    actions[id(h)][held] = STOP
                actions[id(h)][local] = agent.move(pose[k], view, unknown, ep.collided)
            elif ep.stop_log is not None:
                unknown = agent.look(pose[k], view)
                ep.stop_log.append(_evidence_entry(agent, pose[k], view, ep))
                actions[id(h)][local] = agent.move(pose[k], view, unknown, ep.collided)
            else:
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
        t.env_steps += len(rows) + len(parted)
        t.job_steps += len(rows) + len(parted) + sum(ep.partner is not None for *_, ep in rows)
        ended: dict[int, list[int]] = {}
        for h, local, ep in rows + [(h, held, ep) for h, held, ep, _ in parted]:
            action = int(actions[id(h)][local])
            for loc, e in self._advance(h, local, ep, action, infos[id(h)]):
                for job in e.jobs():
                    results[job.key] = job.tracker.result()
                    if e.stop_log is not None and job is e.job:
                        results[job.key]["stop_log"] = e.stop_log
                    if self.on_result is not None:
                        self.on_result(job, results[job.key])
                del h.running[loc]
                ended.setdefault(id(h), []).extend([loc] + ([e.held] if e.held is not None else []))
        for h in houses:  # the houses' next episodes take the finished agents' places
            if id(h) not in ended:
                continue
            h.free.extend(ended[id(h)])
            if h.queue and self.cfg.schedule == "mixed":
                room = len(h.free)  # the finished agents' places
                # a pair waits for a second slot while the house's other agents run
                units = self._take(h.queue, room, len(h.free), wait=bool(h.running))
                if units:
                    self._begin(h, units)
            if h.free and hasattr(h.env, "set_idle"):
                h.env.set_idle(h.free)  # finished agents' envs: not rendered

    def _advance(self, house: _House, local: int, ep: _Episode, action: int, info: dict):
        """Feed the step to the episode's tracker(s) and the loop's failure rules; the (local
        index, episode) of those that ended (a shared episode whose oracle stop registers a
        target parts first)."""
        pose = np.array(info["pose"][local])
        ep.collided = bool(info["collided"][local])
        tr = ep.job.tracker
        before = len(tr.reached)
        done = tr.step(action, pose)
        out = [(local, ep, done)]
        if ep.partner is not None:
            own_done = ep.partner.tracker.step(action, pose)  # no stop here: nothing registers
            if len(tr.reached) > before:  # the oracle stop registered a target: they part
                held = ep.held
                out.append((held, self._part(house, local, ep), own_done))
                self.timing.parted["oracle_stop"] += 1
        return [
            (loc, e) for loc, e, d in out if self._rules(e, d, pose, before if e is ep else None)
        ]

    def _rules(self, ep: _Episode, done: bool, pose: np.ndarray, before: int | None) -> bool:
        """After the trackers' step: the agent learns what was reached (``before``: the
        tracker's count of reached targets before the step, None: nothing new), then the loop's
        failure rules; True: it ended."""
        cfg, tr = self.cfg, ep.job.tracker
        if before is not None:
            for name in tr.reached[before:]:
                ep.agent.target_reached(ep.category[name])
        ep.bumps = ep.bumps + 1 if ep.collided else 0
        ep.lost = ep.lost + 1 if ep.agent.failure else 0
        if not done and ep.bumps >= cfg.stuck_collisions:
            self._fail(ep, "stuck", "collisions")
            return True
        ep.trail.append(pose[:2])
        ep.moves += 1
        if ep.moves > cfg.stuck_window:  # a full window of positions after the first one
            recent = np.stack(ep.trail)
            if (
                not done
                and np.linalg.norm(recent - recent[-1], axis=1).max() < cfg.stuck_distance_m
            ):
                self._fail(ep, "stuck", "no_progress")
                return True
        if not done and ep.lost >= cfg.no_path_steps:
            self._fail(ep, ep.agent.failure)
            return True
        return done

    @staticmethod
    def _fail(ep: _Episode, reason: str, detail: str | None = None) -> None:
        for job in ep.jobs():
            job.tracker.fail(reason, detail)
