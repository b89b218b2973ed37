"""Geodesic distances on a bundle's navigation grid, by fast marching (scikit-fmm, 2nd order).

A field holds, for every navigable cell, the length (m) of the shortest path through navigable
space to a set of target cells; ``inf`` where no path exists. Cell centres are the points: a
field is 0 on its targets and ≈ the centre-to-centre path length elsewhere.
"""

from __future__ import annotations

import numpy as np
import skfmm

from mjnav.scene.grids import GridSpec


def geodesic_field(navigable: np.ndarray, targets: np.ndarray, cell_m: float) -> np.ndarray:
    """(R, C) float64 path length (m) from each cell to the nearest cell of ``targets`` (bool
    (R, C) or flat indices), through ``navigable`` cells only; inf where unreachable."""
    target_mask = np.zeros(navigable.shape, dtype=bool)
    if targets.dtype == bool:
        target_mask |= targets
    else:
        target_mask.flat[np.asarray(targets, dtype=np.int64)] = True
    target_mask &= navigable
    out = np.full(navigable.shape, np.inf)
    if not target_mask.any():
        return out
    phi = np.ma.MaskedArray(np.where(target_mask, -1.0, 1.0), mask=~navigable)
    try:
        dist = skfmm.distance(phi, dx=cell_m, order=2)
    except ValueError:  # every navigable cell is a target
        out[target_mask] = 0.0
        return out
    values = np.ma.filled(dist, np.inf)
    # The zero level set runs half a cell from the targets' centres: measure centre to centre.
    reached = ~np.ma.getmaskarray(dist) & navigable
    out[reached] = values[reached] + cell_m / 2
    out[target_mask] = 0.0
    return out


def nearest_navigable(
    navigable: np.ndarray, spec: GridSpec, xy: np.ndarray
) -> tuple[int, int] | None:
    """The navigable cell nearest to world point ``xy``, or None if there is none."""
    cells = np.argwhere(navigable)
    if len(cells) == 0:
        return None
    centres = spec.to_world(cells)
    k = int(np.argmin(np.linalg.norm(centres - np.asarray(xy)[:2], axis=1)))
    return int(cells[k, 0]), int(cells[k, 1])


def value_at(field: np.ndarray, spec: GridSpec, xy: np.ndarray) -> float:
    """The field at the cell under world point ``xy`` (inf outside the grid)."""
    r, c = spec.to_cell(np.asarray(xy)[:2])
    if not (0 <= r < field.shape[0] and 0 <= c < field.shape[1]):
        return float("inf")
    return float(field[r, c])
