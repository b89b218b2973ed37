"""How the agent steers along a cost field: the path follower both the policy's local planner
and the map-data paths use (a leaf module: numpy only, like :mod:`mjnav.geometry`).

- :func:`pursue`: the follower with look-ahead — aim at the farthest lower cell a straight line
  reaches, go forward when the step is clear and lowers the cost, else turn towards it.
- :class:`TurnGuard`: the rule against turning back and forth between two headings.
- :func:`toward_minimum`: the walk protocol's rule (``collect_map_data sampling=walk``, mjnav's
  earlier data), kept only so that data and the weights trained on it reproduce; everything
  else steers with :func:`pursue`.

Positions are (row, col) on the field's grid, fractional for a point inside a cell; ``yaw``:
0 = +col, π/2 = +row.
"""

from __future__ import annotations

import numpy as np

from mjnav.geometry import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, wrap_angle

TURNS = (TURN_LEFT, TURN_RIGHT)


class TurnGuard:
    """Never back and forth: after ``max_flips`` reversed turns in a row (left, right, …) the
    agent keeps turning the way it last turned until it can go; any other action resets the
    count. ``forget`` drops the last action (an action chosen by someone else came between)."""

    def __init__(self, max_flips: int = 2):
        self.max_flips = max_flips
        self.last: int | None = None
        self.flips = 0

    def __call__(self, action: int | None) -> int | None:
        if action in TURNS and self.last in TURNS and action != self.last:
            self.flips += 1
            if self.flips >= self.max_flips:
                action = self.last
        elif action not in TURNS:
            self.flips = 0
        self.last = action
        return action

    def forget(self) -> None:
        self.last = None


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
