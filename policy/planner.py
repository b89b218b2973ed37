"""Local navigation on the current occupancy map: fast marching on free space inflated by the
agent's radius, turned into the next discrete action; recovery when the simulator reports a
collision. Behind a small interface (``LocalPlanner.act``) so a learned policy can replace it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mjnav.geometry import (
    BODY_RADIUS_M,
    MOVE_FORWARD,
    TURN_LEFT,
    fmm_distance,
    toward_minimum,
)


@dataclass
class PlannerConfig:
    """Schema of ``conf/policy/planner.yaml``."""

    cell_m: float = 0.1
    # the body plus where in its 0.1 m cell an obstacle may lie
    agent_radius_m: float = BODY_RADIUS_M + 0.07
    lookahead_m: float = 0.5  # aim at the path's point this far ahead
    turn_tolerance_deg: float = 12.0
    recovery_steps: int = 36  # after a collision: turn (at most a full turn) until the way is clear
    comfort_m: float = 0.2  # paths closer than this to an obstacle (beyond the radius) are slower


def passable(free: np.ndarray, cfg: PlannerConfig) -> np.ndarray:
    """Cells where the agent's centre fits: ``free`` (bool (H, W)) shrunk by the agent radius
    (``agent_radius_m=0``: ``free`` is already where the agent's centre fits)."""
    if cfg.agent_radius_m <= 0:  # a map already inflated by the agent's radius
        return free.copy()
    # distance from a cell's centre to the nearest obstacle cell's centre, less the half cell to
    # that obstacle's edge
    clearance = ndimage.distance_transform_edt(free) * cfg.cell_m - cfg.cell_m / 2
    return clearance > cfg.agent_radius_m


def reachable_goal(
    free: np.ndarray, start: tuple[int, int], goal: tuple[int, int], cfg: PlannerConfig
) -> tuple[int, int] | None:
    """The cell the agent can reach that lies nearest (straight line) to ``goal`` — the goal
    itself when it is reachable; None when nothing is reachable from ``start``."""
    ok = passable(free, cfg)
    if not ok.any():
        return None
    cells = np.argwhere(ok)
    s = tuple(
        cells[np.argmin(np.abs(cells - np.asarray(start)).sum(1))]
    )  # start may be in a margin
    field = plan_field(ok, s, PlannerConfig(**{**vars(cfg), "agent_radius_m": 0.0}))
    reach = np.argwhere(np.isfinite(field) & ok)
    if len(reach) == 0:
        return None
    return tuple(int(v) for v in reach[np.argmin(np.linalg.norm(reach - np.asarray(goal), axis=1))])


Goal = tuple[int, int] | np.ndarray  # one cell, or a bool (H, W) mask of goal cells


def _goal_mask(goal: Goal, shape: tuple[int, int]) -> np.ndarray:
    if isinstance(goal, np.ndarray) and goal.dtype == bool:
        return goal
    mask = np.zeros(shape, bool)
    mask[goal] = True
    return mask


def plan_field(free: np.ndarray, goal: Goal, cfg: PlannerConfig) -> np.ndarray:
    """Travel cost (m at full speed) to ``goal`` through ``free`` (bool (H, W)) shrunk by the
    agent radius (see :func:`passable`); inf where unreachable. Within ``comfort_m`` of the
    shrunk free space's edge the speed drops (to 0.2 at the edge), so paths keep to the middle
    of gaps and doors instead of grazing their frames. ``goal``: a cell, or a mask of cells (the
    field then leads to the nearest); goal cells are always allowed."""
    goal_mask = _goal_mask(goal, free.shape)
    passable_ = passable(free, cfg) | goal_mask
    speed = None
    if cfg.comfort_m > 0:
        margin = ndimage.distance_transform_edt(passable_) * cfg.cell_m
        speed = np.clip(margin / cfg.comfort_m, 0.2, 1.0)
    return fmm_distance(passable_, goal_mask, cfg.cell_m, speed=speed)


def goal_region(
    free: np.ndarray,
    start: tuple[int, int],
    target: np.ndarray,
    approach_m: float,
    cfg: PlannerConfig,
) -> np.ndarray | None:
    """The cells the agent can reach within ``approach_m`` of the ``target`` cells (bool (H, W):
    an object's predicted cells): where to go to be near the object, whichever side is
    nearest. None when no such cell is reachable."""
    ok = passable(free, cfg)
    # near the object around obstacles, not through a wall: distance through free space
    if not target.any():
        return None
    near = target | (fmm_distance(free, target, cfg.cell_m) <= approach_m)
    cells = np.argwhere(ok)
    if len(cells) == 0:
        return None
    s = tuple(cells[np.argmin(np.abs(cells - np.asarray(start)).sum(1))])
    field = plan_field(
        ok, s, PlannerConfig(**{**vars(cfg), "agent_radius_m": 0.0, "comfort_m": 0.0})
    )
    region = near & ok & np.isfinite(field)
    return region if region.any() else None


class LocalPlanner:
    """FMM on the map → the next of forward / turn left / turn right. A collision marks the cell
    ahead as an obstacle (the map missed it) and replans; a few turns get the agent clear."""

    def __init__(self, cfg: PlannerConfig | None = None):
        self.cfg = cfg or PlannerConfig()
        self._recover = 0
        self._step_out = 0
        self.free: np.ndarray | None = None
        self.goal: tuple[int, int] | None = None
        self.blocked: np.ndarray | None = None  # cells collisions showed to be obstacles (kept)
        self.field: np.ndarray | None = None

    def set_goal(self, free: np.ndarray, goal: Goal) -> None:
        """Plan to ``goal`` (a cell or a mask of cells) on the free-space map ``free`` (bool
        (H, W), cells of ``cell_m``)."""
        if self.blocked is None or self.blocked.shape != free.shape:
            self.blocked = np.zeros(free.shape, bool)
        self.free, self.goal = free & ~self.blocked, goal
        self._goal_mask = _goal_mask(goal, free.shape)
        self.field = plan_field(self.free, goal, self.cfg)

    def _mark_blocked(self, cell: tuple[int, int], yaw: float) -> None:
        ahead = (self.cfg.agent_radius_m + self.cfg.cell_m) / self.cfg.cell_m
        r = int(round(cell[0] + ahead * np.sin(yaw)))
        c = int(round(cell[1] + ahead * np.cos(yaw)))
        h, w = self.free.shape
        for dr in (-1, 0, 1):  # the contact may be off the heading: a 3 × 3 patch
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (
                    0 <= rr < h
                    and 0 <= cc < w
                    and not self._goal_mask[rr, cc]
                    and (rr, cc) != tuple(cell)
                ):
                    self.free[rr, cc] = False
                    self.blocked[rr, cc] = True  # remembered across new goals and maps
        self.field = plan_field(self.free, self.goal, self.cfg)

    def act(self, cell: tuple[int, int], yaw: float, collided: bool) -> int | None:
        """The next action from the agent's ``cell`` and heading ``yaw`` (rad; 0 = +col, π/2 =
        +row); None when no path to the goal exists from the agent's surroundings (an agent that
        the map puts in an obstacle's margin heads for the nearest cell with a path)."""
        if self.field is None:
            raise ValueError("LocalPlanner.act before set_goal")
        if collided:
            self._mark_blocked(cell, yaw)
            self._recover = self.cfg.recovery_steps
        r, c = cell
        w = max(1, int(round(self.cfg.lookahead_m / self.cfg.cell_m)))
        if not np.isfinite(self.field[max(r - w, 0) : r + w + 1, max(c - w, 0) : c + w + 1]).any():
            return None  # no path from anywhere near the agent
        if self._step_out > 0:  # after turning clear: a couple of steps away from the contact
            self._step_out -= 1
            if self._clear_ahead(cell, yaw):
                return MOVE_FORWARD
            self._step_out = 0
        if self._recover > 0:
            # turn until the way ahead is clear on the (updated) map, then step out; a full turn
            # without a clear heading gives up and follows the field again
            self._recover -= 1
            if self._clear_ahead(cell, yaw):
                self._recover, self._step_out = 0, 1
                return MOVE_FORWARD
            return TURN_LEFT
        return self._turn_towards_path(cell, yaw)

    def _clear_ahead(self, cell: tuple[int, int], yaw: float) -> bool:
        """Whether the cells along one step (0.25 m) plus the body ahead are free and not
        blocked."""
        h, w = self.free.shape
        reach = 0.25 + self.cfg.agent_radius_m
        for dist in np.arange(self.cfg.cell_m, reach + 1e-9, self.cfg.cell_m / 2):
            r = int(round(cell[0] + dist / self.cfg.cell_m * np.sin(yaw)))
            c = int(round(cell[1] + dist / self.cfg.cell_m * np.cos(yaw)))
            if not (0 <= r < h and 0 <= c < w) or not self.free[r, c]:
                return False
        return True

    def _turn_towards_path(self, cell: tuple[int, int], yaw: float) -> int:
        w = max(1, int(round(self.cfg.lookahead_m / self.cfg.cell_m)))
        tol = np.deg2rad(self.cfg.turn_tolerance_deg)
        return toward_minimum(self.field, np.asarray(cell, float), yaw, w, tol)
