"""Top-down grids of a scene: the navigation grid, the ground-truth semantic grid, view points.

Grids are row = y, column = x; cell (r, c) is centred at ``origin + (c + 0.5, r + 0.5) * cell_m``.
Both grids share ``origin``; the semantic grid's cells are a multiple of the navigation grid's.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from mjnav.categories import CATEGORY_ID, FREE_SPACE, VOID
from mjnav.geometry import GridFrame, fmm_distance
from mjnav.scene.columns import cells_in_bounds, column_intervals
from mjnav.scene.objects import SceneObject

OBSTACLE_MIN_HEIGHT_M = 0.05  # parts lower than this pass under the agent (its ground clearance)
SEMANTIC_MIN_HEIGHT_M = 0.02  # parts lower than this do not show on the semantic map


GridSpec = GridFrame  # the one grid-frame type (mjnav.geometry)


def grid_for_bounds(
    bounds: tuple[float, float, float, float], cell_m: float, margin_m: float = 0.5
) -> GridSpec:
    """A grid that covers ``bounds`` (x0, y0, x1, y1) plus a margin, snapped to 0.1 m."""
    x0, y0, x1, y1 = bounds
    origin = np.floor((np.array([x0, y0]) - margin_m) * 10) / 10
    far = np.ceil((np.array([x1, y1]) + margin_m) * 10) / 10
    shape = tuple(int(round(v)) for v in ((far - origin) / cell_m)[::-1])
    return GridSpec(origin, cell_m, shape)


def _columns(obj: SceneObject, spec: GridSpec):
    """Yield (rows, cols, bottom, top) for each part of ``obj`` over the cells it may cover."""
    for eq, hull in zip(obj.hull_equations, obj.world_hulls, strict=False):
        rows, cols, xy = cells_in_bounds(
            hull.min(0)[:2], hull.max(0)[:2], spec.origin, spec.cell_m, spec.shape
        )
        if xy.size:
            shape = (rows.stop - rows.start, cols.stop - cols.start)
            bottom, top = column_intervals(eq, xy)
            yield rows, cols, bottom.reshape(shape), top.reshape(shape)


def floor_mask(rooms_rects: list[tuple], spec: GridSpec) -> np.ndarray:
    """Cells whose centre lies on a room's floor (inside a wall-centreline rectangle)."""
    c = spec.centres()
    mask = np.zeros(spec.shape, dtype=bool)
    for x0, y0, x1, y1 in rooms_rects:
        mask |= (c[..., 0] >= x0) & (c[..., 0] < x1) & (c[..., 1] >= y0) & (c[..., 1] < y1)
    return mask


def obstacle_mask(objects: list[SceneObject], spec: GridSpec, body_height_m: float) -> np.ndarray:
    """Cells whose column meets any object between the floor and the agent's height."""
    mask = np.zeros(spec.shape, dtype=bool)
    for obj in objects:
        for rows, cols, bottom, top in _columns(obj, spec):
            mask[rows, cols] |= (
                (bottom <= top) & (bottom < body_height_m) & (top > OBSTACLE_MIN_HEIGHT_M)
            )
    return mask


def navigation_grid(
    objects: list[SceneObject],
    rooms_rects: list[tuple],
    spec: GridSpec,
    agent_radius_m: float,
    body_height_m: float,
) -> np.ndarray:
    """(R, C) bool: where the centre of an agent of ``agent_radius_m`` can stand."""
    blocked = obstacle_mask(objects, spec, body_height_m) | ~floor_mask(rooms_rects, spec)
    clearance_m = ndimage.distance_transform_edt(~blocked) * spec.cell_m
    return clearance_m > agent_radius_m


def semantic_grid(
    objects: list[SceneObject], rooms_rects: list[tuple], spec: GridSpec, body_height_m: float
) -> np.ndarray:
    """(R, C) uint8 category ids of an orthographic top-down view of the slice [0, body height]:
    floor → free-space, outside the house → void, objects → the highest surface in the slice."""
    grid = np.where(floor_mask(rooms_rects, spec), FREE_SPACE, VOID).astype(np.uint8)
    height = np.full(spec.shape, -np.inf)
    for obj in objects:
        if obj.category == "free-space":
            continue
        cid = CATEGORY_ID[obj.category]
        for rows, cols, bottom, top in _columns(obj, spec):
            top_in = np.minimum(top, body_height_m)
            hit = (bottom <= top) & (bottom < body_height_m) & (top_in > SEMANTIC_MIN_HEIGHT_M)
            win = hit & (top_in > height[rows, cols])
            height[rows, cols] = np.where(win, top_in, height[rows, cols])
            grid[rows, cols] = np.where(win, cid, grid[rows, cols])
    return grid


def object_footprint(obj: SceneObject, spec: GridSpec) -> np.ndarray:
    """(R, C) bool: cells under any part of ``obj`` (at any height). An object thinner than a
    cell (a picture on a wall) covers no cell centre: it gets the cells its box touches."""
    mask = np.zeros(spec.shape, dtype=bool)
    for rows, cols, bottom, top in _columns(obj, spec):
        mask[rows, cols] |= bottom <= top
    if not mask.any():
        lo, hi = spec.to_cell(obj.aabb[0, :2]), spec.to_cell(obj.aabb[1, :2])
        lo, hi = np.clip(lo, 0, np.array(spec.shape) - 1), np.clip(hi, 0, np.array(spec.shape) - 1)
        mask[lo[0] : hi[0] + 1, lo[1] : hi[1] + 1] = True
    return mask


def view_points(
    obj: SceneObject,
    navigable: np.ndarray,
    spec: GridSpec,
    success_distance_m: float,
    walls: np.ndarray | None = None,
) -> np.ndarray:
    """Flat indices of navigable cells within ``success_distance_m`` of ``obj``'s footprint. With
    ``walls`` ((R, C) bool, the structure's cells) the distance is measured around them, so a
    cell on the other side of a wall is not a view point of the object behind it."""
    footprint = object_footprint(obj, spec)
    if not footprint.any():
        return np.zeros(0, dtype=np.int64)
    pad = int(np.ceil(success_distance_m / spec.cell_m)) + 2
    rr, cc = np.nonzero(footprint)
    r0, r1 = max(rr.min() - pad, 0), min(rr.max() + pad + 1, spec.shape[0])
    c0, c1 = max(cc.min() - pad, 0), min(cc.max() + pad + 1, spec.shape[1])
    fp = footprint[r0:r1, c0:c1]
    dist_m = ndimage.distance_transform_edt(~fp) * spec.cell_m
    if walls is not None:
        d = fmm_distance(~walls[r0:r1, c0:c1], fp, spec.cell_m)
        dist_m = np.maximum(dist_m, d)  # never nearer than the straight line
    near = (dist_m <= success_distance_m) & navigable[r0:r1, c0:c1]
    lr, lc = np.nonzero(near)
    return np.ravel_multi_index((lr + r0, lc + c0), spec.shape)


def connected_components(navigable: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components of the navigable cells: (labels, count)."""
    return ndimage.label(navigable, structure=np.ones((3, 3), dtype=int))


def main_component(navigable: np.ndarray) -> np.ndarray:
    """(R, C) bool: the largest 8-connected region of navigable cells (all False if none)."""
    labels, n = connected_components(navigable)
    if n == 0:
        return np.zeros_like(navigable, dtype=bool)
    return labels == np.bincount(labels.ravel())[1:].argmax() + 1
