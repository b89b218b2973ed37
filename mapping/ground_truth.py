"""Ground-truth egocentric crops cut from a scene's top-down semantic grid at the agent's pose
(plain arrays in, plain arrays out: ``mapping`` never imports the simulator)."""

from __future__ import annotations

import numpy as np

FREE_SPACE, VOID = 17, 0  # category ids of the vocabulary (mjnav.categories)
UNKNOWN, OCCUPIED, FREE = 0, 1, 2


def semantic_crop(
    grid: np.ndarray, origin: np.ndarray, cell_m: float, pose: np.ndarray, size: int
) -> np.ndarray:
    """(S, S) category ids around ``pose`` (x, y, yaw), agent at the centre facing up, by
    nearest-neighbour lookup in ``grid`` (rows = y, cols = x from ``origin``); void outside."""
    offs = (np.arange(size) + 0.5 - size / 2) * cell_m
    rows, cols = np.meshgrid(offs, offs, indexing="ij")
    fwd, left = -rows, -cols
    c, s = np.cos(pose[2]), np.sin(pose[2])
    x = pose[0] + c * fwd - s * left
    y = pose[1] + s * fwd + c * left
    gc = np.floor((x - origin[0]) / cell_m).astype(int)
    gr = np.floor((y - origin[1]) / cell_m).astype(int)
    inside = (gr >= 0) & (gr < grid.shape[0]) & (gc >= 0) & (gc < grid.shape[1])
    out = np.full((size, size), VOID, dtype=grid.dtype)
    out[inside] = grid[gr[inside], gc[inside]]
    return out


def occupancy_from_semantic(crop: np.ndarray) -> np.ndarray:
    """Spatial ground truth: free-space → free, void → unknown, any object or wall → occupied."""
    out = np.full(crop.shape, OCCUPIED, dtype=np.uint8)
    out[crop == FREE_SPACE] = FREE
    out[crop == VOID] = UNKNOWN
    return out
