"""Running one episode of the multi-object task: which targets are reached, when it ends, why,
and its metrics.

Stop handling: with ``oracle_stop=false`` the agent must call stop on a view point of a remaining
target category to register it, and a stop elsewhere ends the episode (as ObjectNav and MultiON
do); with ``oracle_stop=true`` a category is registered as soon as the agent stands on one of its
view points (the agent's own stops change nothing) — or, with ``oracle_register=departure``, as
it steps off them (the agent's last chance to stop there: what an episode-level stop calibration
replays, policy.stop_replay.replay_stop). The step budget is ``max_steps_per_target``
× N (the thesis's text, 4.2.1) or, when set, ``max_steps_total`` (its table A.1: 500 in all).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjnav.errors import ConfigError
from mjnav.geometry import STOP
from mjnav.task.episode import Episode
from mjnav.task.geodesic import geodesic_field
from mjnav.task.goals import SceneGoals
from mjnav.task.metrics import episode_metrics


@dataclass
class TaskConfig:
    """Schema of ``task:`` in ``conf/evaluate.yaml`` (the task the evaluation runs)."""

    oracle_stop: bool = False
    max_steps_per_target: int = 500
    max_steps_total: int = 0  # > 0 overrides the per-target budget (thesis table A.1: 500)
    # oracle stop: a category registers as the agent arrives on one of its view points
    # (arrival), or as it steps off them (departure: the whole visit is the agent's to log)
    oracle_register: str = "arrival"

    def validate(self) -> None:
        if self.oracle_register not in REGISTER_MODES:
            raise ConfigError(
                f"task.oracle_register={self.oracle_register!r}: use one of "
                f"{', '.join(REGISTER_MODES)}"
            )

    def budget(self, num_targets: int) -> int:
        return (
            self.max_steps_total
            if self.max_steps_total > 0
            else self.max_steps_per_target * num_targets
        )


REGISTER_MODES = ("arrival", "departure")
UNREACHABLE = "unreachable"  # a wrong stop's detail when no remaining target can be reached


def wrong_stop_distance(record: dict) -> float | None:
    """A ``wrong_stop`` record's geodesic distance (m) to the nearest remaining target, read back
    from its ``failure_detail`` (:meth:`EpisodeTracker._nearest_remaining`; inf: unreachable);
    None for other records and for records made before the detail existed."""
    if record.get("failure") != "wrong_stop":
        return None
    detail = record.get("failure_detail") or ""
    if detail == UNREACHABLE:
        return float("inf")
    parts = detail.split()
    return float(parts[1]) if len(parts) == 3 and parts[2] == "m" else None


class EpisodeTracker:
    """Feed it every step's action and the pose after it; read ``done`` and ``result()``."""

    def __init__(self, episode: Episode, goals: SceneGoals, cfg: TaskConfig):
        if (
            episode.scene_id != goals.bundle.manifest["name"]
            and episode.scene_id != goals.bundle.path.name
        ):
            raise ConfigError(
                f"episode {episode.episode_id} is for scene {episode.scene_id}, not {goals.bundle.path.name}"
            )
        missing = [c for c in episode.object_categories if c not in goals.categories]
        if missing:
            raise ConfigError(
                f"episode {episode.episode_id}: scene {episode.scene_id} has no reachable {', '.join(missing)}"
            )
        self.episode, self.goals, self.cfg = episode, goals, cfg
        self.remaining = list(episode.object_categories)
        self.reached: list[str] = []
        self.steps, self.path_m = 0, 0.0
        self.failure: str | None = None
        self.failure_detail: str | None = None
        self.position = np.array(episode.start_position[:2], dtype=float)
        self.budget = cfg.budget(len(episode.object_categories))
        cfg.validate()
        self.late = cfg.oracle_stop and cfg.oracle_register == "departure"
        self.pending: list[str] = []  # late registration: the remaining targets stood on
        if self.late:
            self.pending = self._on(self._cell(self.position))
        elif cfg.oracle_stop:
            self._register(self._cell(self.position), all_there=True)

    @property
    def done(self) -> bool:
        return not self.remaining or self.failure is not None

    def _cell(self, xy: np.ndarray) -> int:
        spec = self.goals.bundle.nav_spec
        r, c = spec.to_cell(xy)
        r, c = int(np.clip(r, 0, spec.shape[0] - 1)), int(np.clip(c, 0, spec.shape[1] - 1))
        return r * spec.shape[1] + c

    def _on(self, cell: int) -> list[str]:
        """The remaining target categories whose view points hold the flat cell ``cell``."""
        return [c for c in self.remaining if self.goals.reached(c, cell)]

    def standing_on(self) -> list[str]:
        """The remaining target categories whose view points hold the agent's cell: where a
        stop now registers them (departure registration keeps them as ``pending``)."""
        return list(self.pending) if self.late else self._on(self._cell(self.position))

    def _register_late(self, final: bool) -> None:
        """Departure registration: the pending categories the agent stepped off (all of them at
        the episode's last step), then what it stands on now."""
        here = self._on(self._cell(self.position))
        gone = self.pending + here if final else [c for c in self.pending if c not in here]
        for c in dict.fromkeys(gone):
            self.remaining.remove(c)
            self.reached.append(c)
        self.pending = [c for c in here if c in self.remaining]

    def _register(self, cell: int, all_there: bool) -> bool:
        hits = self._on(cell)
        for c in hits if all_there else hits[:1]:
            self.remaining.remove(c)
            self.reached.append(c)
        return bool(hits)

    def step(self, action: int, pose: np.ndarray) -> bool:
        """Account one step: ``action`` taken, ``pose`` (x, y, yaw) reached. Returns ``done``."""
        if self.done:
            raise ConfigError(
                f"episode {self.episode.episode_id} is over ({self.failure or 'success'}); reset it"
            )
        xy = np.array(pose, dtype=float)[:2]  # a copy: env buffers are reused
        self.path_m += float(np.linalg.norm(xy - self.position))
        self.position = xy
        self.steps += 1
        cell = self._cell(xy)
        if self.late:
            self._register_late(final=self.steps >= self.budget)
        elif self.cfg.oracle_stop:
            self._register(cell, all_there=True)
        elif action == STOP and not self._register(cell, all_there=True):
            self.failure, self.failure_detail = "wrong_stop", self._nearest_remaining(cell)
        if self.remaining and self.failure is None and self.steps >= self.budget:
            self.failure = "step_budget"
        return self.done

    def _nearest_remaining(self, cell: int) -> str:
        """Where a wrong stop was: the remaining target category nearest to the flat navigation
        cell ``cell`` and its geodesic distance, "chair 1.35 m" (a near miss or a false
        detection far from any target), from the main navigable region's cell nearest to it
        (a stop beside furniture can be on a cell the body does not fit); "unreachable" when no
        remaining target can be reached from there."""
        nav = self.goals.main_component
        if not nav.flat[cell]:
            cells = np.flatnonzero(nav)
            rc = np.stack(np.unravel_index(cells, nav.shape), 1)
            here = np.array(np.unravel_index(cell, nav.shape))
            cell = int(cells[np.argmin(((rc - here) ** 2).sum(1))])
        # one field from the stop (not the targets' cached fields: one per instance, kept)
        field = geodesic_field(nav, np.array([cell]), self.goals.bundle.nav_spec.cell_m).ravel()
        d = {c: float(field[self.goals.view_points(c)].min()) for c in self.remaining}
        best = min(self.remaining, key=lambda c: d[c])  # ties: the episode's order
        return f"{best} {d[best]:.2f} m" if np.isfinite(d[best]) else UNREACHABLE

    def fail(self, reason: str, detail: str | None = None) -> None:
        """End the episode for a reason the agent knows (stuck, no_path); ``detail``: which
        rule fired (kept in the record as ``failure_detail``)."""
        if not self.done:
            self.failure, self.failure_detail = reason, detail

    def result(self) -> dict:
        """Per-episode record: metrics, what was reached, why it ended."""
        ep = self.episode
        d_all = float(ep.info["geodesic_distance"])
        start = self._cell(np.array(ep.start_position[:2]))
        d_reached = self.goals.shortest_route(start, self.reached)[0] if self.reached else 0.0
        metrics = episode_metrics(
            len(ep.object_categories), len(self.reached), self.path_m, d_all, d_reached
        )
        return {
            "episode_id": ep.episode_id,
            "scene_id": ep.scene_id,
            "categories": list(ep.object_categories),
            "reached": list(self.reached),
            "steps": self.steps,
            "path_length_m": round(self.path_m, 4),
            "geodesic_distance_m": d_all,
            "reached_route_m": round(d_reached, 4),
            "failure": None if not self.remaining else (self.failure or "unfinished"),
            "failure_detail": self.failure_detail if self.remaining else None,
            "oracle_stop": self.cfg.oracle_stop,
            "step_budget": self.budget,
            **metrics,
        }


def open_house(scene_dir) -> tuple:
    """A house's bundle and its goals (view points, routes): what an evaluation loads once per
    house for all of its episodes."""
    from mjnav.scene.loader import load_bundle

    bundle = load_bundle(scene_dir)
    return bundle, SceneGoals.from_bundle(bundle)


def tracker_for(episode: Episode, goals: SceneGoals, oracle_stop: bool, task) -> EpisodeTracker:
    """The episode's tracker in one stop mode under ``task`` (a TaskConfig)."""
    from dataclasses import replace

    return EpisodeTracker(episode, goals, replace(task, oracle_stop=oracle_stop))
