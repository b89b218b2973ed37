"""The multi-object agent: a semantic map (μ, σ per class), goal selection (eq. 3.3), the local
planner, and the stop decision, turned into one action per step.

Maps come from outside (:class:`MapView`, on a global grid ``map_frame``): the L2M ensemble's
predictions with what the agent observed, or the ground truth for the oracle baseline. The agent
plans on a free-space map of its own (``free_frame``, which may be finer):

- ``planner.map=observed`` (default): obstacles are what the depth projection observed occupied
  and where the agent collided; the predicted occupancy only makes unobserved cells dearer to
  cross (``planner.predicted_cost``), never blocks a cell observed free — a door the agent saw
  open stays open; unobserved cells are crossed at a cost (``planner.unknown_cost``).
- ``planner.map=predicted``: mjnav's earlier rule — cells with predicted occupancy below
  ``planner.occupied_threshold`` are free, the rest blocked.

Own stop (``stop.rule``): ``evidence`` (default) stops where the agent has itself seen a target
class within reach — enough projected points of the class (the segmenter's labels) within
``stop.distance_m`` through free space, making up a share of what it saw there, with μ agreeing;
thresholds calibrated on val map windows (``tools/calibrate_stop.py``); a map without observations
(the oracle's) stops on μ ≥ ``stop.threshold``. ``thesis``: L2M's rule, a cell with μ ≥
``stop.threshold`` within reach.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from mjnav.geometry import STOP, TURN_RIGHT, GridFrame, fmm_distance
from policy.goals import (
    Candidate,
    GoalConfig,
    PolicyConfigError,
    TravelMap,
    select_frontier,
    select_greedy,
    select_path,
)
from policy.planner import (
    LocalPlanner,
    PlannerConfig,
    goal_region,
    passable,
    reachable_from,
    reachable_goal,
)

FRONTIER = -1  # the category of a frontier goal (exploration, not a target)
SELECTORS = {"eq33": select_path, "greedy": select_greedy, "frontier": select_greedy}
STOP_RULES = ("evidence", "thesis")


@dataclass
class MapView:
    """What an agent gets to know of its map at one step (``map_frame`` unless said)."""

    mu: np.ndarray  # (C, H, W) class probabilities
    sigma: np.ndarray | None  # (C, H, W) their standard deviation, or None (not asked for)
    # (H', W') bool on the agent's ``free_frame``: where its centre fits, known exactly (the
    # oracle's navigation grid); None: the agent builds its own from the layers below
    free: np.ndarray | None = None
    occupancy: np.ndarray | None = None  # (H, W) predicted P(occupied)
    obstacles: np.ndarray | None = None  # (H, W) bool: observed occupied (depth projection)
    unknown: np.ndarray | None = None  # (H, W) bool: never observed; None: all known
    # (C, H, W) points per class (above the floor) the agent observed in its latest steps (a
    # window's worth: the own stop's evidence)
    labels: np.ndarray | None = None


THRESHOLDS = ("min_points", "min_share", "min_mu")  # the evidence rule's


@dataclass
class StopConfig:
    """Schema of ``agent.stop``: when the agent calls stop itself (see the module docstring)."""

    rule: str = "evidence"  # evidence | thesis
    distance_m: float = 0.9  # a target this close counts (< the success distance)
    threshold: float = 0.75  # thesis: μ_c needed (L2M's value)
    # evidence: points of the class within reach, their share of the points seen there, and the
    # best μ_c within reach. null (default): the calibration of the labels' source, stored beside
    # the segmenter's weights as <segmenter>.stop.json by tools/calibrate_stop.py write=true
    # (policy.stop_calibration.stop_for; the shipped files and their thresholds:
    # weights/README.md); a value set here wins
    min_points: int | None = None
    min_share: float | None = None
    min_mu: float | None = None
    # evidence: the rule must hold on this many consecutive steps (1: the step's evidence
    # alone); null: the calibration's where one is read (episode-level calibrations choose it,
    # tools/calibrate_stop_episodes.py), else 1
    persist: int | None = None

    def unset(self) -> list[str]:
        """The evidence rule's thresholds left to the calibration (None)."""
        return [k for k in THRESHOLDS if getattr(self, k) is None]

    def validate(self) -> None:
        if self.rule not in STOP_RULES:
            raise PolicyConfigError(
                f"agent.stop.rule={self.rule!r}: use one of {', '.join(STOP_RULES)}"
            )
        if self.persist is not None and self.persist < 1:
            raise PolicyConfigError(f"agent.stop.persist={self.persist} must be >= 1")

    def passes(self, points: np.ndarray, share: np.ndarray, mu_max: np.ndarray) -> np.ndarray:
        """The evidence rule on per-class statistics (arrays of one shape)."""
        if self.unset():
            raise PolicyConfigError(
                f"agent.stop.{', '.join(self.unset())} unset: take them from the segmenter's "
                "calibration (policy.stop_calibration.stop_for) or set them"
            )
        return (
            (np.asarray(points) >= self.min_points)
            & (np.asarray(share) >= self.min_share)
            & (np.asarray(mu_max) >= self.min_mu)
        )


def stop_statistics(
    labels: np.ndarray, mu: np.ndarray, reach: np.ndarray, cats: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per class of ``cats``, within the ``reach`` cells (bool (h, w)) of a patch: the observed
    points of the class, their share of all observed points there, and the best μ. ``labels``:
    (C, h, w) point counts."""
    mu_max = np.array([mu[c][reach].max() if reach.any() else 0.0 for c in cats])
    seen = labels[:, reach]
    total = max(float(seen.sum()), 1.0)
    points = np.array([float(seen[c].sum()) for c in cats])
    return points, points / total, mu_max


@dataclass
class AgentConfig:
    """Schema of ``agent:`` in ``conf/evaluate.yaml``."""

    goals: GoalConfig = field(default_factory=GoalConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    stop: StopConfig = field(default_factory=StopConfig)
    # eq33: the thesis's multi-object objective; greedy: one target at a time; frontier: the
    # nearest frontier until a target is seen (maps without prediction)
    strategy: str = "eq33"
    approach_m: float = 0.7  # head for the reachable cells this close to the chosen instance
    explore_m: float = 1.0  # frontier: cells the agent came this close to count as explored


class MultiObjectAgent:
    """One episode's agent. ``act`` takes the current map view and pose, returns an action."""

    def __init__(
        self,
        targets: list[int],
        map_frame: GridFrame,
        free: np.ndarray,
        free_frame: GridFrame,
        cfg: AgentConfig | None = None,
    ):
        self.cfg = cfg or AgentConfig()
        self.cfg.goals.validate()
        self.cfg.stop.validate()
        self.cfg.planner.validate()
        if self.cfg.strategy not in SELECTORS:
            raise PolicyConfigError(
                f"policy.strategy={self.cfg.strategy!r}: use one of {', '.join(SELECTORS)}"
            )
        self.remaining = list(targets)
        self.map_frame, self.free, self.free_frame = map_frame, free, free_frame
        self.cost: np.ndarray | None = None  # (H', W') ≥ 1 per metre on free_frame; None: 1
        self.planner = LocalPlanner(self.cfg.planner)
        self.path: list[Candidate] = []
        self.steps_since_plan = 0
        self.failure: str | None = None
        self._frontier: tuple[int, int] | None = None  # the frontier being explored
        self._near: np.ndarray | None = None  # cells the agent has been within explore_m of
        # free space on the semantic map's grid (goal selection, the stop check), where ``free``
        # is on another (finer, inflated) grid; None: ``free`` itself
        self.map_free: np.ndarray | None = None
        # where the agent's centre fits on the semantic map's grid (goal selection), where known
        # exactly (the oracle's); None: ``map_free`` or ``free`` shrunk by the agent's radius
        self.map_passable: np.ndarray | None = None
        # free space on ``free_frame`` where ``free`` is already shrunk by the agent's radius (the
        # oracle's navigation grid): distances to an object are measured through it
        self.space: np.ndarray | None = None
        # instances the agent stood by without the target being reached (geodesic legs): left
        # out of later plans
        self.excluded: list[Candidate] = []
        self._arrived = 0  # steps in a row in the goal region of the first target
        self._streak = 0  # steps in a row the stop's evidence rule held (stop.persist)

    def target_reached(self, category: int) -> None:
        """The task registered ``category``: drop it and re-plan."""
        if category in self.remaining:
            self.remaining.remove(category)
        self.path = []

    @property
    def will_plan(self) -> bool:
        """Whether the next ``act`` selects goals (and so needs σ)."""
        return not self.path or self.steps_since_plan >= self.cfg.goals.replan_every

    def observe(self, view: MapView) -> None:
        """Build the planning map from ``view`` (see the module docstring)."""
        pc = self.cfg.planner
        if view.free is not None:
            self.free, self.cost = view.free, None
        elif pc.map == "predicted" or view.obstacles is None:
            if view.occupancy is None:
                return  # nothing new (the oracle's map)
            self.free, self.cost = view.occupancy < pc.occupied_threshold, None
        else:
            self.free = ~view.obstacles
            cost = None
            if view.unknown is not None and view.unknown.any():
                extra = pc.unknown_cost
                if view.occupancy is not None:
                    extra = extra + pc.predicted_cost * view.occupancy
                cost = np.where(view.unknown, 1.0 + extra, 1.0)
            self.cost = cost
        if (
            self.planner.field is not None
            and self.steps_since_plan > 0
            and self.steps_since_plan % pc.refresh_every == 0
        ):
            self.planner.update_map(self.free, self.cost)

    # -- goals ---------------------------------------------------------------------------------
    def travel_map(self) -> TravelMap | None:
        """The map geodesic legs are measured on (the semantic map's grid); None with the
        thesis's Euclidean legs."""
        if self.cfg.goals.legs != "geodesic":
            return None
        pc = self.cfg.planner
        if self.free_frame.same_as(self.map_frame):
            free = self.free & ~self.planner.blocked_on(self.free.shape)
            return TravelMap(passable(free, pc), self.map_frame.cell_m, self.cost, free)
        free = self.map_free if self.map_free is not None else np.ones(self.map_frame.shape, bool)
        ok = self.map_passable
        if ok is None:
            ok = passable(free, PlannerConfig(cell_m=self.map_frame.cell_m))
        return TravelMap(ok, self.map_frame.cell_m, None, free | ok)

    def _plan(self, pose: np.ndarray, view: MapView, unknown: np.ndarray | None) -> None:
        mu = view.mu
        sigma = view.sigma if view.sigma is not None else np.zeros_like(mu)
        start = self.map_frame.cell(pose)
        self.path = SELECTORS[self.cfg.strategy](
            start,
            mu,
            sigma,
            self.remaining,
            self.cfg.goals,
            self.travel_map(),
            self.path,
            self.excluded,
        )
        if self.cfg.strategy == "frontier":  # only targets the map has actually seen
            self.path = [c for c in self.path if c.mu >= self.cfg.stop.threshold]
        # the map the local planner plans on: with the cells collisions blocked
        free = self.free & ~self.planner.blocked_on(self.free.shape)
        start_free = self.free_frame.cell(pose)
        # no target worth heading for (geodesic legs: no candidate reaches goals.explore_below;
        # frontier: none seen) other than instances already passed: explore the nearest frontier
        if self.cfg.strategy == "frontier" or self.cfg.goals.legs == "geodesic":
            if not self.path and unknown is not None:
                reach = reachable_from(free, start_free, self.cfg.planner)
                cell = self._kept_frontier(pose, unknown, reach)
                if cell is None:
                    cell = select_frontier(
                        start_free, free & ~unknown, unknown, yaw=float(pose[2]), reachable=reach
                    )
                self._frontier = cell
                if cell is not None:
                    xy = self.free_frame.world(cell)
                    self.path = [Candidate(FRONTIER, self.map_frame.cell(xy), 0.0, 0.0)]
        # nothing else left, not even a frontier: look again at the instances passed (going
        # back to one before the house is explored would loop between it and the exclusion)
        if not self.path and self.excluded:
            self.excluded = []
            return self._plan(pose, view, unknown)
        if not self.path and self._forget_collisions():
            return self._plan(pose, view, unknown)
        self.steps_since_plan = 0
        if not self.path:
            return
        first = self.path[0]
        goal = None
        if first.category != FRONTIER:
            target = self._instance_cells(first, mu)
            goal = goal_region(
                free, start_free, target, self.cfg.approach_m, self.cfg.planner, self.space
            )
        if goal is None:
            goal_xy = self.map_frame.world(first.cell)
            goal = reachable_goal(free, start_free, self.free_frame.cell(goal_xy), self.cfg.planner)
        if goal is None:
            if self._forget_collisions():
                return self._plan(pose, view, unknown)
            self.path = []
            return
        self.planner.set_goal(self.free, goal, self.cost)

    def _forget_collisions(self) -> bool:
        """Clear the cells collisions blocked, where there are any (True). A bump at a door's
        frame blocks a 3 × 3 patch ahead, which can seal a narrow passage — and the agent in
        with it: when nothing is reachable any more, they are forgotten."""
        blocked = self.planner.blocked
        if blocked is None or not blocked.any():
            return False
        blocked[:] = False
        return True

    def _at_goal(self, cell: tuple[int, int]) -> bool:
        """Whether the agent has stood in its first target's goal region for two steps without
        the target being reached (the task registers a target as it arrives): that instance is
        not what the map said (geodesic legs) — it is left out and the agent plans anew. A
        frontier reached: the agent plans anew at once."""
        first = self.path[0]
        field = self.planner.field
        if field is None or self.cfg.goals.legs != "geodesic":
            return False
        self._arrived = self._arrived + 1 if field[cell] == 0 else 0
        if first.category == FRONTIER:  # a frontier reached: on to the next one
            if self._arrived:
                self.path, self._arrived, self._frontier = [], 0, None
                return True
            return False
        if self._arrived < 2:
            return False
        self.excluded.append(first)
        self.path, self._arrived = [], 0
        return True

    def _passed(self, pose: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        if self._near is None or self._near.shape != shape:
            self._near = np.zeros(shape, bool)
        r, c = self.free_frame.cell(pose)
        k = int(np.ceil(self.cfg.explore_m / self.free_frame.cell_m))
        rr, cc = np.ogrid[-k : k + 1, -k : k + 1]
        disc = rr**2 + cc**2 <= k**2
        r0, c0 = r - k, c - k
        sub = self._near[max(r0, 0) : r + k + 1, max(c0, 0) : c + k + 1]
        sub |= disc[
            max(0, -r0) : max(0, -r0) + sub.shape[0], max(0, -c0) : max(0, -c0) + sub.shape[1]
        ]
        return self._near

    def _kept_frontier(
        self, pose: np.ndarray, unknown: np.ndarray, reachable: np.ndarray
    ) -> tuple[int, int] | None:
        """The frontier being explored, while it still borders the unknown, is not reached and
        can still be reached (committing to it avoids swinging between frontiers as the map
        grows)."""
        cell = self._frontier
        if cell is None or not reachable[cell]:
            return None
        here = np.asarray(self.free_frame.cell(pose))
        r, c = cell
        near_unknown = unknown[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2].any()
        if (
            not near_unknown
            or np.linalg.norm(here - np.asarray(cell)) * self.free_frame.cell_m < 0.5
        ):
            return None
        return cell

    def _instance_cells(self, cand: Candidate, mu: np.ndarray) -> np.ndarray:
        """The chosen instance's cells (its blob of μ around the candidate cell), on the
        free-space frame."""
        blob = mu[cand.category] >= max(self.cfg.goals.min_score, 0.5 * cand.mu)
        labels, _ = ndimage.label(blob, structure=np.ones((3, 3), dtype=int))
        mine = labels == labels[cand.cell] if labels[cand.cell] else np.zeros_like(blob)
        mine[cand.cell] = True
        if self.free_frame.same_as(self.map_frame):
            return mine
        h, w = self.free.shape
        rows = self.free_frame.origin[1] + (np.arange(h) + 0.5) * self.free_frame.cell_m
        cols = self.free_frame.origin[0] + (np.arange(w) + 0.5) * self.free_frame.cell_m
        r = np.clip(
            ((rows - self.map_frame.origin[1]) / self.map_frame.cell_m).astype(int),
            0,
            mine.shape[0] - 1,
        )
        c = np.clip(
            ((cols - self.map_frame.origin[0]) / self.map_frame.cell_m).astype(int),
            0,
            mine.shape[1] - 1,
        )
        return mine[r[:, None], c[None, :]]

    def _window(self, pose: np.ndarray):
        """The patch of the semantic grid around the agent that ``stop.distance_m`` can reach:
        its slices and the cells within that straight-line distance."""
        dist = self.cfg.stop.distance_m
        r, c = self.map_frame.cell(pose)
        rad = int(np.ceil(dist / self.map_frame.cell_m))
        h, w = self.map_frame.shape
        r0, r1, c0, c1 = max(r - rad, 0), min(r + rad + 1, h), max(c - rad, 0), min(c + rad + 1, w)
        rr, cc = np.ogrid[r0 - r : r1 - r, c0 - c : c1 - c]
        near = (rr**2 + cc**2) * self.map_frame.cell_m**2 <= dist**2
        return (slice(r0, r1), slice(c0, c1)), near

    def _reach(self, pose: np.ndarray, hit: np.ndarray | None = None):
        """The cells of :meth:`_window` within ``stop.distance_m`` of the agent around the
        obstacles of its map (where that map shares the semantic grid; ``hit`` cells of the
        patch may be entered): (slices, mask)."""
        sl, near = self._window(pose)
        if self.map_free is not None:
            free_map = self.map_free
        elif self.free.shape == tuple(self.map_frame.shape):
            free_map = self.free & ~self.planner.blocked_on(self.free.shape)
        else:
            return sl, near
        r, c = self.map_frame.cell(pose)
        r, c = r - sl[0].start, c - sl[1].start
        free = free_map[sl].copy()
        if hit is not None:
            free |= hit
        free[r, c] = True
        here = np.zeros(free.shape, bool)
        here[r, c] = True
        d = fmm_distance(free, here, self.map_frame.cell_m)
        return sl, near & (d <= self.cfg.stop.distance_m)

    def should_stop(self, pose: np.ndarray, view: MapView) -> bool:
        """The agent's own stop (``stop.rule``, see the module docstring), for any remaining
        target within reach — measured around the obstacles of its free-space map where that
        map shares the semantic map's grid (not through a wall)."""
        st, mu = self.cfg.stop, view.mu
        # the thesis's rule; and for a map without observations (the oracle's), whose μ is the
        # evidence itself
        if st.rule == "thesis" or view.labels is None:
            # candidates within the straight-line window: a target's cells are mostly on
            # obstacles (furniture), which the free-space reach below enters only as ``hit``
            sl, near = self._window(pose)
            confident = [c for c in self.remaining if (mu[c][sl][near] >= st.threshold).any()]
            for cat in confident:  # the target's own cells are entered
                hit = mu[cat][sl] >= st.threshold
                sl, reach = self._reach(pose, hit)
                if (hit & reach).any():
                    return True
            return False
        points, share, mu_max = self.stop_evidence(pose, view)
        self._streak = self._streak + 1 if st.passes(points, share, mu_max).any() else 0
        if self._streak < (st.persist or 1):
            return False
        self._streak = 0
        return True

    def stop_evidence(
        self, pose: np.ndarray, view: MapView
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The evidence rule's statistics (:func:`stop_statistics`) for each of
        ``self.remaining``, in its order: within ``stop.distance_m`` of the agent through its
        free space, the target's own labelled cells entered."""
        labels = view.labels
        sl, _ = self._window(pose)
        hit = labels[:, sl[0], sl[1]].sum(0) > 0
        sl, reach = self._reach(pose, hit)
        patch = labels[:, sl[0], sl[1]]
        return stop_statistics(patch, view.mu[:, sl[0], sl[1]], reach, self.remaining)

    def act(self, pose: np.ndarray, view: MapView, collided: bool, own_stop: bool) -> int:
        """The next action; with ``own_stop`` the agent decides when to stop. ``view.unknown``:
        cells never observed (the frontier strategy explores them; cells the agent passed within
        ``explore_m`` of count as explored even if the camera never saw them — the floor right
        beside furniture is below its field of view)."""
        unknown = self.look(pose, view)
        if own_stop and self.should_stop(pose, view):
            return STOP
        return self.move(pose, view, unknown, collided)

    def look(self, pose: np.ndarray, view: MapView) -> np.ndarray | None:
        """The first part of :meth:`act`: take in the step's maps; the cells still to explore
        (or None). Then :meth:`should_stop` may be asked, then :meth:`move`."""
        self.observe(view)
        unknown = view.unknown
        if unknown is not None and unknown.shape != self.free.shape:
            unknown = None
        if unknown is not None:
            unknown = unknown & ~self._passed(pose, unknown.shape)
        return unknown

    def move(
        self, pose: np.ndarray, view: MapView, unknown: np.ndarray | None, collided: bool
    ) -> int:
        """The rest of :meth:`act` when the agent does not stop: plan (when due) and step."""
        if self.will_plan:
            self._plan(pose, view, unknown)
        self.steps_since_plan += 1
        if not self.path:
            self.failure = "no_target_seen"
            return TURN_RIGHT  # turn and look
        cell = self.free_frame.cell(pose)
        if self._at_goal(cell):
            return TURN_RIGHT  # look around; the next step plans anew
        action = self.planner.act(cell, float(pose[2]), collided)
        if action is None:  # the goal cannot be reached from here: plan anew
            self.failure = "no_path"
            self.path, self._frontier = [], None
            return TURN_RIGHT
        return action
