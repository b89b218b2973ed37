"""Geodesic distances on a bundle's navigation grid, by fast marching (scikit-fmm, 2nd order).

A field holds, for every navigable cell, the length (m) of the shortest path through navigable
space to a set of target cells; ``inf`` where no path exists. Cell centres are the points: a
field is 0 on its targets and ≈ the centre-to-centre path length elsewhere.
"""

from __future__ import annotations

import numpy as np
import skfmm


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
