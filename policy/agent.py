"""The multi-object agent: a semantic map (μ, σ per class), goal selection (eq. 3.3), the local
planner, and the stop decision, turned into one action per step.

Maps come from outside as plain arrays on a global grid (``origin``, ``cell_m``): the L2M
ensemble's predictions, or the ground truth for the oracle baseline. Planning runs on a free-space
map of the agent's own (which may be finer).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from mjnav.geometry import STOP, SUCCESS_DISTANCE_M, TURN_RIGHT, GridFrame, fmm_distance
from policy.goals import (
    Candidate,
    GoalConfig,
    PolicyConfigError,
    select_frontier,
    select_greedy,
    select_path,
)
from policy.planner import LocalPlanner, PlannerConfig, goal_region, reachable_goal

FRONTIER = -1  # the category of a frontier goal (exploration, not a target)
SELECTORS = {"eq33": select_path, "greedy": select_greedy, "frontier": select_greedy}


@dataclass
class AgentConfig:
    """Schema of ``conf/policy/agent.yaml``."""

    goals: GoalConfig = field(default_factory=GoalConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    # eq33: the thesis's multi-object objective; greedy: one target at a time; frontier: the
    # nearest frontier until a target is seen (maps without prediction)
    strategy: str = "eq33"
    stop_threshold: float = 0.75  # μ_c needed to stop for a target (L2M's value)
    success_distance_m: float = SUCCESS_DISTANCE_M
    approach_m: float = 0.7  # head for the reachable cells this close to the chosen instance
    explore_m: float = 1.0  # frontier: cells the agent came this close to count as explored
    stop_distance_m: float = 0.9  # own stop: a confident target cell this close (< success)


class MultiObjectAgent:
    """One episode's agent. ``act`` takes the current maps and pose, returns an action."""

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
        if self.cfg.strategy not in SELECTORS:
            raise PolicyConfigError(
                f"policy.strategy={self.cfg.strategy!r}: use one of {', '.join(SELECTORS)}"
            )
        self.remaining = list(targets)
        self.map_frame, self.free, self.free_frame = map_frame, free, free_frame
        self.planner = LocalPlanner(self.cfg.planner)
        self.path: list[Candidate] = []
        self.steps_since_plan = 0
        self.failure: str | None = None
        self._frontier: tuple[int, int] | None = None  # the frontier being explored
        self._near: np.ndarray | None = None  # cells the agent has been within explore_m of
        # free space on the semantic map's grid for the stop check, where ``free`` is on another
        # (finer, inflated) grid; None: ``free`` itself
        self.map_free: np.ndarray | None = None

    def target_reached(self, category: int) -> None:
        """The task registered ``category``: drop it and re-plan."""
        if category in self.remaining:
            self.remaining.remove(category)
        self.path = []

    @property
    def will_plan(self) -> bool:
        """Whether the next ``act`` selects goals (and so needs σ)."""
        return not self.path or self.steps_since_plan >= self.cfg.goals.replan_every

    def update_free(self, free: np.ndarray) -> None:
        """A new free-space map (same frame) for the next plan."""
        self.free = free

    def _plan(
        self, pose: np.ndarray, mu: np.ndarray, sigma: np.ndarray, unknown: np.ndarray | None
    ) -> None:
        start = self.map_frame.cell(pose)
        self.path = SELECTORS[self.cfg.strategy](start, mu, sigma, self.remaining, self.cfg.goals)
        if self.cfg.strategy == "frontier":
            # only targets the map has actually seen; else explore
            self.path = [c for c in self.path if c.mu >= self.cfg.stop_threshold]
            if not self.path and unknown is not None:
                cell = self._kept_frontier(pose, unknown)
                if cell is None:
                    cell = select_frontier(
                        self.free_frame.cell(pose),
                        self.free & ~unknown,
                        unknown,
                        yaw=float(pose[2]),
                    )
                self._frontier = cell
                if cell is not None:
                    xy = self.free_frame.world(cell)
                    self.path = [Candidate(FRONTIER, self.map_frame.cell(xy), 0.0, 0.0)]
        self.steps_since_plan = 0
        if not self.path:
            return
        first = self.path[0]
        start_free = self.free_frame.cell(pose)
        goal = None
        if first.category != FRONTIER:
            target = self._instance_cells(first, mu)
            goal = goal_region(self.free, start_free, target, self.cfg.approach_m, self.cfg.planner)
        if goal is None:
            goal_xy = self.map_frame.world(first.cell)
            goal = reachable_goal(
                self.free, start_free, self.free_frame.cell(goal_xy), self.cfg.planner
            )
        if goal is None:
            self.path = []
            return
        self.planner.set_goal(self.free, goal)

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

    def _kept_frontier(self, pose: np.ndarray, unknown: np.ndarray) -> tuple[int, int] | None:
        """The frontier being explored, while it still borders the unknown and is not reached
        (committing to it avoids swinging between frontiers as the map grows)."""
        cell = self._frontier
        if cell is None:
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

    def should_stop(self, pose: np.ndarray, mu: np.ndarray) -> bool:
        """The agent's own stop: its map says, with μ above the threshold, that a remaining
        target lies within ``stop_distance_m`` — measured around the obstacles of its free-space
        map where that map shares the semantic map's grid (not through a wall)."""
        r, c = self.map_frame.cell(pose)
        rad = int(np.ceil(self.cfg.stop_distance_m / self.map_frame.cell_m))
        h, w = mu.shape[1:]
        r0, r1, c0, c1 = max(r - rad, 0), min(r + rad + 1, h), max(c - rad, 0), min(c + rad + 1, w)
        rr, cc = np.ogrid[r0 - r : r1 - r, c0 - c : c1 - c]
        near = (rr**2 + cc**2) * self.map_frame.cell_m**2 <= self.cfg.stop_distance_m**2
        confident = [
            cat
            for cat in self.remaining
            if (mu[cat, r0:r1, c0:c1][near] >= self.cfg.stop_threshold).any()
        ]
        free_map = self.map_free if self.map_free is not None else self.free
        if not confident or free_map.shape != mu.shape[1:]:
            return bool(confident)
        # distance from the agent through free space (the target's own cells are entered)
        free = free_map[r0:r1, c0:c1].copy()
        free[r - r0, c - c0] = True
        here = np.zeros(free.shape, bool)
        here[r - r0, c - c0] = True
        for cat in confident:
            hit = mu[cat, r0:r1, c0:c1] >= self.cfg.stop_threshold
            d = fmm_distance(free | hit, here, self.map_frame.cell_m)
            if (hit & near & (d <= self.cfg.stop_distance_m)).any():
                return True
        return False

    def act(
        self,
        pose: np.ndarray,
        mu: np.ndarray,
        sigma: np.ndarray,
        collided: bool,
        own_stop: bool,
        unknown: np.ndarray | None = None,
    ) -> int:
        """The next action; with ``own_stop`` the agent decides when to stop. ``unknown``:
        cells of the free-space frame never observed (the frontier strategy explores them;
        cells the agent passed within ``explore_m`` of count as explored even if the camera never
        saw them — the floor right beside furniture is below its field of view)."""
        if unknown is not None:
            unknown = unknown & ~self._passed(pose, unknown.shape)
        if own_stop and self.should_stop(pose, mu):
            return STOP
        if self.will_plan:
            self._plan(pose, mu, sigma if sigma is not None else np.zeros_like(mu), unknown)
        self.steps_since_plan += 1
        if not self.path:
            self.failure = "no_target_seen"
            return TURN_RIGHT  # turn and look
        action = self.planner.act(self.free_frame.cell(pose), float(pose[2]), collided)
        if action is None:
            self.failure = "no_path"
            self.path = []
            return TURN_RIGHT
        return action
