"""Vertical columns through convex parts: where a part is, seen from above, and from which height
to which. The exact basis of the navigation grid, the top-down semantic grid and "what does this
surface rest on" in placement, for any convex part in any pose.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def hull_equations(points: np.ndarray) -> np.ndarray:
    """(F, 4) facet planes n·x + d <= 0 (inside) of the convex hull of ``points`` (V, 3)."""
    try:
        return ConvexHull(points).equations
    except QhullError:  # flat parts (a picture's canvas): thicken by a hair
        jitter = np.random.default_rng(0).normal(scale=1e-4, size=points.shape)
        return ConvexHull(points + jitter).equations


def column_intervals(equations: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each (x, y) in ``xy`` (P, 2): the z interval [bottom, top] of the vertical line inside
    the hull; bottom > top where the line misses it.
    """
    n_xy, n_z, d = equations[:, :2], equations[:, 2], equations[:, 3]
    rhs = -(xy @ n_xy.T + d)  # (P, F): n_z * z <= rhs
    up, down, side = n_z > 1e-9, n_z < -1e-9, np.abs(n_z) <= 1e-9
    top = np.min(rhs[:, up] / n_z[up], axis=1) if up.any() else np.full(len(xy), np.inf)
    bottom = np.max(rhs[:, down] / n_z[down], axis=1) if down.any() else np.full(len(xy), -np.inf)
    if side.any():
        outside = np.any(rhs[:, side] < -1e-9, axis=1)
        bottom = np.where(outside, np.inf, bottom)
    return bottom, top


def cells_in_bounds(
    lo_xy: np.ndarray, hi_xy: np.ndarray, origin: np.ndarray, cell_m: float, shape: tuple[int, int]
) -> tuple[slice, slice, np.ndarray]:
    """Grid rows/cols whose centres may fall in [lo, hi] and those centres (R*C, 2) in metres.

    Grids are row = y, col = x, cell (r, c) centred at origin + ((c + 0.5), (r + 0.5)) * cell_m.
    """
    c0 = max(int(np.floor((lo_xy[0] - origin[0]) / cell_m)), 0)
    c1 = min(int(np.ceil((hi_xy[0] - origin[0]) / cell_m)) + 1, shape[1])
    r0 = max(int(np.floor((lo_xy[1] - origin[1]) / cell_m)), 0)
    r1 = min(int(np.ceil((hi_xy[1] - origin[1]) / cell_m)) + 1, shape[0])
    xs = origin[0] + (np.arange(c0, max(c1, c0)) + 0.5) * cell_m
    ys = origin[1] + (np.arange(r0, max(r1, r0)) + 0.5) * cell_m
    gx, gy = np.meshgrid(xs, ys)
    return slice(r0, max(r1, r0)), slice(c0, max(c1, c0)), np.stack([gx.ravel(), gy.ravel()], 1)
