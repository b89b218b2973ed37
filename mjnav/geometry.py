"""The shared facts of space and the body, said once (a leaf module: numpy and scikit-fmm only,
so ``mapping`` and ``policy`` may import it, see DESIGN.md).

- :class:`GridFrame`: where a grid lies — rows = y, cols = x from ``origin`` (world x, y of the
  lower-left corner), square cells of ``cell_m``; cell (r, c) is centred at
  ``origin + (c + 0.5, r + 0.5) · cell_m``. Every grid of mjnav (navigation, semantic, the
  agents' global maps) uses it.
- :func:`wrap_angle`: angles to [-π, π).
- The discrete actions and their ids (Habitat's order).
- :class:`Body`: the robot body (thesis table A.1) and the success distance, the one record
  the simulator, the bundles, furniture placement and the planner read; L2M's sensor height.
- :func:`fmm_distance`: fast-marching distance through free cells with one convention for the
  half cell between a source cell's centre and FMM's zero level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3
ACTION_NAMES = ("stop", "move_forward", "turn_left", "turn_right")

CAMERA_HEIGHT_M = 1.25  # L2M's sensor height


@dataclass
class Body:
    """The agent's body: a cylinder of ``radius_m`` and ``height_m`` (thesis table A.1) that
    reaches a target within ``success_distance_m`` of its footprint. The simulator's agent
    (``sim.agent.body``), a bundle's navigable grid and view points (``bundle.body``, recorded in
    its manifest), furniture placement and the planner's clearance all read this record; a
    simulator whose body differs from the one a bundle was made for refuses the bundle."""

    radius_m: float = 0.18
    height_m: float = 1.5
    success_distance_m: float = 1.0


BODY = Body()


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angles (rad) wrapped to [-π, π)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclass
class GridFrame:
    """A grid's placement (see the module docstring)."""

    origin: np.ndarray  # (2,) world x, y of the grid's lower-left corner, m
    cell_m: float
    shape: tuple[int, int]  # (rows = y, cols = x)

    def __post_init__(self):
        self.origin = np.asarray(self.origin, dtype=float)
        self.shape = (int(self.shape[0]), int(self.shape[1]))

    def to_cell(self, xy: np.ndarray) -> np.ndarray:
        """World (…, 2) → integer (row, col) (…, 2); may lie outside the grid."""
        rc = np.floor((np.asarray(xy)[..., :2] - self.origin) / self.cell_m).astype(int)
        return rc[..., ::-1]

    def cell(self, xy: np.ndarray) -> tuple[int, int]:
        """One world point → its (row, col), clamped to the grid."""
        r, c = self.to_cell(np.asarray(xy)[:2])
        return int(np.clip(r, 0, self.shape[0] - 1)), int(np.clip(c, 0, self.shape[1] - 1))

    def to_world(self, rc: np.ndarray) -> np.ndarray:
        """(row, col) (…, 2) → world x, y of the cell centre."""
        rc = np.asarray(rc)
        return self.origin + (rc[..., ::-1] + 0.5) * self.cell_m

    def world(self, cell: tuple[int, int]) -> np.ndarray:
        """One cell → the world x, y of its centre."""
        return self.to_world(np.asarray(cell, dtype=float))

    def centres(self) -> np.ndarray:
        """(R, C, 2) world x, y of every cell centre."""
        xs = self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.cell_m
        ys = self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.cell_m
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], -1)

    def egocentric_crop(
        self, grid: np.ndarray, pose: np.ndarray, size: int, cell_m: float, fill: int
    ) -> np.ndarray:
        """(S, S) values of ``grid`` (on this frame) around ``pose`` (x, y, yaw): the agent at
        the crop's centre facing up (row 0 ahead, column 0 to its left), ``cell_m`` per crop
        cell, nearest cell; ``fill`` outside the grid. The training labels' crop (L2M's)."""
        offs = (np.arange(size) + 0.5 - size / 2) * cell_m
        rows, cols = np.meshgrid(offs, offs, indexing="ij")
        fwd, left = -rows, -cols
        c, s = np.cos(pose[2]), np.sin(pose[2])
        x, y = pose[0] + c * fwd - s * left, pose[1] + s * fwd + c * left
        gc = np.floor((x - self.origin[0]) / self.cell_m).astype(int)
        gr = np.floor((y - self.origin[1]) / self.cell_m).astype(int)
        inside = (gr >= 0) & (gr < grid.shape[0]) & (gc >= 0) & (gc < grid.shape[1])
        out = np.full((size, size), fill, dtype=grid.dtype)
        out[inside] = grid[gr[inside], gc[inside]]
        return out

    def same_as(self, other: GridFrame) -> bool:
        return (
            self.cell_m == other.cell_m
            and tuple(self.shape) == tuple(other.shape)
            and np.allclose(self.origin, other.origin)
        )


def toward_minimum(
    field: np.ndarray,
    position: np.ndarray,
    yaw: float,
    window: int,
    tolerance_rad: float,
) -> int | None:
    """The path follower: the discrete action that heads for the lowest cell of ``field`` (a
    distance or cost field, (R, C), inf where unreachable) within ``window`` cells of
    ``position`` ((row, col), fractional for a point inside a cell): turn towards it while the
    heading error exceeds ``tolerance_rad``, else forward. ``yaw``: 0 = +col, π/2 = +row. None
    when no reachable cell lies in the window."""
    r, c = int(np.floor(position[0] + 0.5)), int(np.floor(position[1] + 0.5))
    r0, c0 = max(r - window, 0), max(c - window, 0)
    patch = field[r0 : r + window + 1, c0 : c + window + 1]
    if patch.size == 0 or not np.isfinite(patch).any():
        return None
    tr, tc = np.unravel_index(int(np.argmin(patch)), patch.shape)
    heading = np.arctan2(tr + r0 - position[0], tc + c0 - position[1])
    err = float(wrap_angle(heading - yaw))
    if abs(err) > tolerance_rad:
        return TURN_LEFT if err > 0 else TURN_RIGHT
    return MOVE_FORWARD


def segment_clear(passable: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the straight segment from ``a`` to ``b`` ((row, col), fractional; cell (r, c)
    spans r − 0.5 … r + 0.5 around its centre) stays on ``passable`` cells, sampled every
    quarter cell (``a``'s own cell is not checked)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(int(np.ceil(np.abs(b - a).max() * 4)), 1)
    t = np.arange(1, n + 1) / n
    pts = np.floor(a + (b - a) * t[:, None] + 0.5).astype(int)
    h, w = passable.shape
    if (pts < 0).any() or (pts[:, 0] >= h).any() or (pts[:, 1] >= w).any():
        return False
    own = (pts == np.floor(a + 0.5).astype(int)).all(1)
    return bool(passable[pts[~own, 0], pts[~own, 1]].all())


def pursue(
    field: np.ndarray,
    passable: np.ndarray,
    position: np.ndarray,
    yaw: float,
    lookahead: float,
    tolerance_rad: float,
    step: float,
    turn_rad: float = np.deg2rad(10.0),
) -> int | None:
    """The path follower with look-ahead: aim at the lowest cell of ``field`` (a cost field, inf
    where unreachable) within ``lookahead`` cells of ``position`` ((row, col), fractional) that
    a straight line on ``passable`` reaches — the path's farthest visible point, so the agent
    cuts no corner and does not stop and turn at every cell; go forward when the heading error
    is within ``tolerance_rad`` and the next ``step`` cells along the heading are passable, else
    turn towards the aim (in place, ``turn_rad`` a turn). Where the way towards the aim is blocked
    (the step would leave ``passable`` or not lower the cost), the agent steps along its heading
    if that makes progress, else turns the shorter way to the nearest heading that does — never
    back and forth between two blocked headings. An agent off ``passable`` (in an obstacle's margin) aims
    at the lowest cell it can see through any cell of finite cost. None when no reachable cell
    lies within the look-ahead. ``yaw``: 0 = +col, π/2 = +row."""
    r, c = int(np.floor(position[0] + 0.5)), int(np.floor(position[1] + 0.5))
    k = int(np.ceil(lookahead))
    r0, c0 = max(r - k, 0), max(c - k, 0)
    patch = field[r0 : r + k + 1, c0 : c + k + 1]
    rr, cc = np.nonzero(np.isfinite(patch))
    if len(rr) == 0:
        return None
    cells = np.stack([rr + r0, cc + c0], 1)
    near = ((cells - np.asarray(position)) ** 2).sum(1) <= lookahead**2
    cells = cells[near]
    if len(cells) == 0:
        return None
    order = np.argsort(field[cells[:, 0], cells[:, 1]], kind="stable")
    inside = 0 <= r < field.shape[0] and 0 <= c < field.shape[1] and passable[r, c]
    here = field[r, c] if 0 <= r < field.shape[0] and 0 <= c < field.shape[1] else np.inf
    pos = np.asarray(position, float)
    # on the passable map first; where no heading makes progress there (a one-cell passage on
    # a diagonal), through any cell of finite cost (the margins the field crosses slowly)
    # and last, where even that fails (a diagonal passage a cell wide), any step whose end is
    # lower (the simulator's collision check is the final word)
    # (built only when needed: the follower runs every step)
    maps = (passable, lambda: np.isfinite(field), lambda: np.ones(field.shape, bool))
    for ok in maps if inside else maps[1:]:
        ok = ok() if callable(ok) else ok
        action = _decide(field, ok, cells, order, pos, here, yaw, tolerance_rad, step, turn_rad)
        if action is not None:
            return action
    return TURN_LEFT


def _decide(field, ok, cells, order, pos, here, yaw, tolerance_rad, step, turn_rad) -> int | None:
    """:func:`pursue`'s choice on the map ``ok``; None when no heading makes progress."""
    aim = None
    for i in order[:64]:
        if field[tuple(cells[i])] >= here:
            break  # nothing lower is visible
        if segment_clear(ok, pos, cells[i]):
            aim = cells[i]
            break
    if aim is None:  # no lower cell in sight: the lowest one nearby, as toward_minimum does
        aim = cells[order[0]]
    err = float(wrap_angle(np.arctan2(aim[0] - pos[0], aim[1] - pos[1]) - yaw))

    def gains(turns: int) -> bool:  # a step after ``turns`` turns is clear and lowers the cost
        a = yaw + turns * turn_rad
        end = pos + step * np.array([np.sin(a), np.cos(a)])
        e = np.floor(end + 0.5).astype(int)
        if not (0 <= e[0] < field.shape[0] and 0 <= e[1] < field.shape[1]):
            return False
        return bool(field[e[0], e[1]] < here and segment_clear(ok, pos, end))

    toward = int(np.round(err / turn_rad))
    if toward == 0 or abs(err) <= tolerance_rad:
        if gains(0):
            return MOVE_FORWARD
    elif gains(toward):  # the way towards the aim is open: turn to it
        return TURN_LEFT if err > 0 else TURN_RIGHT
    # the way towards the aim is blocked (a corner, a bumped obstacle): step along if the heading
    # now makes progress, else turn the shorter way to the nearest heading that does
    if toward != 0 and gains(0):
        return MOVE_FORWARD
    n = int(np.ceil(np.pi / turn_rad))
    for j in range(1, n + 1):
        for turns in (j, -j) if err >= 0 else (-j, j):
            if gains(turns):
                return TURN_LEFT if turns > 0 else TURN_RIGHT
    return None


def fmm_distance(
    free: np.ndarray,
    sources: np.ndarray,
    cell_m: float,
    order: int = 2,
    speed: np.ndarray | None = None,
) -> np.ndarray:
    """(R, C) float64 length (m) of the shortest path through ``free`` cells from each cell's
    centre to the nearest centre of a ``sources`` cell (bool (R, C); source cells are passable
    even where ``free`` is not); 0 on the sources, inf where unreachable.

    FMM's zero level set runs between a source cell and its neighbours, half a cell from the
    source's centre: the half cell is added back, so distances are centre to centre. With
    ``speed`` ((R, C), > 0) the result is the travel time at that speed per cell (a cost field),
    with the same half cell at unit speed."""
    import skfmm

    out = np.full(free.shape, np.inf)
    if not sources.any():
        return out
    passable = free | sources
    phi = np.ma.MaskedArray(np.where(sources, -1.0, 1.0), mask=~passable)
    try:
        if speed is None:
            d = skfmm.distance(phi, dx=cell_m, order=order)
        else:
            d = skfmm.travel_time(phi, speed, dx=cell_m, order=order)
    except ValueError:  # every passable cell is a source
        out[sources] = 0.0
        return out
    reached = ~np.ma.getmaskarray(d) & passable
    out[reached] = np.ma.filled(d, np.inf)[reached] + cell_m / 2
    out[sources] = 0.0
    return out
