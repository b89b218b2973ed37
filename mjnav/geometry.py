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
