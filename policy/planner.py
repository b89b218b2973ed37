"""Local navigation on the current occupancy map: fast marching on free space inflated by the
agent's radius, turned into the next discrete action; recovery when the simulator reports a
collision. Behind a small interface (``LocalPlanner.act``) so a learned policy can replace it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mjnav.geometry import (
    BODY,
    MOVE_FORWARD,
    fmm_distance,
)
from mjnav.steer import TurnGuard, pursue

MAPS = ("observed", "predicted")


@dataclass
class PlannerConfig:
    """Schema of ``agent.planner`` in ``conf/evaluate.yaml``."""

    cell_m: float = 0.1
    # the inflation: the body (mjnav.geometry.BODY) plus where in its 0.1 m cell an obstacle may lie
    agent_radius_m: float = BODY.radius_m + 0.07
    lookahead_m: float = 0.5  # aim at the path's point this far ahead
    turn_tolerance_deg: float = 12.0
    comfort_m: float = 0.2  # paths closer than this to an obstacle (beyond the radius) are slower
    # free cells within the radius of an obstacle (the margin) are crossed at this speed, so an
    # agent that finds itself there (a bump, a tight start) has a way out; 0: never
    margin_speed: float = 0.1
    # the planning map (policy.agent): observed — obstacles seen by depth or bumped into,
    # predicted occupancy a cost; predicted — free where predicted occupancy < occupied_threshold
    map: str = "observed"
    occupied_threshold: float = 0.5
    unknown_cost: float = 0.5  # extra cost per metre through a never-observed cell
    predicted_cost: float = 3.0  # … plus this × its predicted occupancy
    refresh_every: int = 5  # steps between re-computations of the path field on the new map

    def validate(self) -> None:
        if self.map not in MAPS:
            raise ValueError(f"agent.planner.map={self.map!r}: use one of {', '.join(MAPS)}")
        if self.refresh_every < 1:
            raise ValueError(f"agent.planner.refresh_every={self.refresh_every} must be >= 1")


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
) -> np.ndarray | None:
    """The cells the agent can reach within 0.3 m of the reachable cell nearest (straight line)
    to ``goal`` (bool (H, W); around the goal itself when it is reachable); None when nothing is
    reachable from ``start``."""
    ok = passable(free, cfg)
    reachable = _reachable(free, ok, start, cfg) & ok
    reach = np.argwhere(reachable)
    if len(reach) == 0:
        return None
    best = reach[np.argmin(np.linalg.norm(reach - np.asarray(goal), axis=1))]
    # a disc of the reachable cells around it: a step of 0.25 m cannot land on a single cell
    k = max(1, int(np.ceil(0.3 / cfg.cell_m)))
    rr, cc = np.ogrid[: free.shape[0], : free.shape[1]]
    disc = (rr - best[0]) ** 2 + (cc - best[1]) ** 2 <= k**2
    return disc & reachable


Goal = tuple[int, int] | np.ndarray  # one cell, or a bool (H, W) mask of goal cells


def _goal_mask(goal: Goal, shape: tuple[int, int]) -> np.ndarray:
    if isinstance(goal, np.ndarray) and goal.dtype == bool:
        return goal
    mask = np.zeros(shape, bool)
    mask[goal] = True
    return mask


def plan_field(
    free: np.ndarray, goal: Goal, cfg: PlannerConfig, cost: np.ndarray | None = None
) -> np.ndarray:
    """Travel cost (m at full speed) to ``goal`` through ``free`` (bool (H, W)) shrunk by the
    agent radius (see :func:`passable`); inf where unreachable. Within ``comfort_m`` of the
    shrunk free space's edge the speed drops (to 0.2 at the edge), so paths keep to the middle
    of gaps and doors instead of grazing their frames. ``cost`` ((H, W) ≥ 1): each cell's cost
    per metre on top (unobserved cells, predicted obstacles). ``goal``: a cell, or a mask of
    cells (the field then leads to the nearest); goal cells are always allowed."""
    return _field(free, _goal_mask(goal, free.shape), cfg, cost)[0]


def _field(
    free: np.ndarray, goal_mask: np.ndarray, cfg: PlannerConfig, cost: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`plan_field` and the passable cells it used (``free`` shrunk, the goal cells)."""
    passable_ = passable(free, cfg) | goal_mask
    speed = None
    if cfg.comfort_m > 0:
        margin = ndimage.distance_transform_edt(passable_) * cfg.cell_m
        speed = np.clip(margin / cfg.comfort_m, 0.2, 1.0)
    domain = passable_
    if cfg.margin_speed > 0:  # the obstacles' margins: crossed only to get out, or if no other way
        domain = passable_ | free
        speed = np.where(passable_, 1.0 if speed is None else speed, cfg.margin_speed)
    if cost is not None:
        speed = (1.0 if speed is None else speed) / cost
    return fmm_distance(domain, goal_mask, cfg.cell_m, speed=speed), passable_


def goal_region(
    free: np.ndarray,
    start: tuple[int, int],
    target: np.ndarray,
    approach_m: float,
    cfg: PlannerConfig,
    space: np.ndarray | None = None,
) -> np.ndarray | None:
    """The cells the agent can reach within ``approach_m`` of the ``target`` cells (bool (H, W):
    an object's predicted cells): where to go to be near the object, whichever side is
    nearest. None when no such cell is reachable."""
    ok = passable(free, cfg)
    # near the object around obstacles, not through a wall: distance through free space
    # (``space``: the free space itself where ``free`` is already shrunk by the agent's radius)
    if not target.any():
        return None
    near = target | (
        fmm_distance(free if space is None else space, target, cfg.cell_m) <= approach_m
    )
    region = near & ok & _reachable(free, ok, start, cfg)
    return region if region.any() else None


def reachable_from(free: np.ndarray, start: tuple[int, int], cfg: PlannerConfig) -> np.ndarray:
    """The cells :func:`plan_field` can lead the agent to from ``start`` on ``free`` (bool
    (H, W))."""
    return _reachable(free, passable(free, cfg), start, cfg)


def _reachable(
    free: np.ndarray, ok: np.ndarray, start: tuple[int, int], cfg: PlannerConfig
) -> np.ndarray:
    """The cells :func:`plan_field` can lead the agent to from ``start`` (bool (H, W)): its
    4-connected region of ``free`` where the margins may be crossed (``margin_speed`` > 0), else
    of ``ok`` (``free`` shrunk by the radius) — from the agent's own cell, or the nearest one of
    that region where a bump put it outside."""
    domain = free if cfg.margin_speed > 0 else ok
    cells = np.argwhere(domain)
    if len(cells) == 0:
        return np.zeros(free.shape, bool)
    s = tuple(start)
    if not domain[s]:
        s = tuple(cells[np.argmin(np.abs(cells - np.asarray(start)).sum(1))])
    labels, _ = ndimage.label(domain)  # 4-connected, as fast marching propagates
    return labels == labels[s]


class LocalPlanner:
    """FMM on the map → the next of forward / turn left / turn right. A collision marks the cell
    ahead as an obstacle (the map missed it) and replans; a few turns get the agent clear."""

    def __init__(self, cfg: PlannerConfig | None = None):
        self.cfg = cfg or PlannerConfig()
        self.free: np.ndarray | None = None
        self.goal: tuple[int, int] | None = None
        self.blocked: np.ndarray | None = None  # cells collisions showed to be obstacles (kept)
        self.field: np.ndarray | None = None
        self.cost: np.ndarray | None = None
        self._guard = TurnGuard(max_flips=2)  # left, right, left…: keep turning one way

    def blocked_on(self, shape: tuple[int, int]) -> np.ndarray:
        """The cells collisions showed to be obstacles (bool ``shape``), kept across goals."""
        if self.blocked is None or self.blocked.shape != tuple(shape):
            self.blocked = np.zeros(shape, bool)
        return self.blocked

    def set_goal(self, free: np.ndarray, goal: Goal, cost: np.ndarray | None = None) -> None:
        """Plan to ``goal`` (a cell or a mask of cells) on the free-space map ``free`` (bool
        (H, W), cells of ``cell_m``) with per-cell ``cost`` (see :func:`plan_field`)."""
        self.goal = goal
        self._goal_mask = _goal_mask(goal, free.shape)
        self.update_map(free, cost)

    def update_map(self, free: np.ndarray, cost: np.ndarray | None = None) -> None:
        """The same goal on a new map (the agent saw more)."""
        self.free = free & ~self.blocked_on(free.shape)
        self.cost = cost
        self._refield()

    def _refield(self) -> None:
        # (the passable cells the field was computed on: the follower keeps to them)
        self.field, self.passable = _field(self.free, self._goal_mask, self.cfg, self.cost)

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
        self._refield()

    def act(self, cell: tuple[int, int], yaw: float, collided: bool) -> int | None:
        """The next action from the agent's ``cell`` and heading ``yaw`` (rad; 0 = +col, π/2 =
        +row): :func:`~mjnav.steer.pursue` along the field, a collision first marking the
        cells ahead blocked (the field then leads around them); None when no path to the goal
        exists from the agent's surroundings: where the agent stands on free space and neither
        its cell nor the eight around it have a finite cost (cells the field reaches beyond
        them, across cells a collision blocked, are no way out; an agent a bump left on an
        obstacle cell aims at what it can see)."""
        if self.field is None:
            raise ValueError("LocalPlanner.act before set_goal")
        if collided and self._guard.last == MOVE_FORWARD:  # bumped into something ahead
            self._mark_blocked(cell, yaw)
        r, c = cell
        around = self.field[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2]
        if self.free[r, c] and not np.isfinite(around).any():
            return None
        look = self.cfg.lookahead_m / self.cfg.cell_m
        action = pursue(
            self.field,
            self.passable,
            np.asarray(cell, float),
            yaw,
            look,
            np.deg2rad(self.cfg.turn_tolerance_deg),
            0.25 / self.cfg.cell_m,
        )
        return self._guard(action)
