"""Geodesic distances on a bundle's navigation grid, by fast marching (scikit-fmm, 2nd order).

A field holds, for every navigable cell, the length (m) of the shortest path through navigable
space to a set of target cells; ``inf`` where no path exists. Cell centres are the points: a
field is 0 on its targets and ≈ the centre-to-centre path length elsewhere.
"""

from __future__ import annotations

import numpy as np

from mjnav.geometry import fmm_distance


def geodesic_field(navigable: np.ndarray, targets: np.ndarray, cell_m: float) -> np.ndarray:
    """(R, C) float64 path length (m) from each cell to the nearest cell of ``targets`` (bool
    (R, C) or flat indices), through ``navigable`` cells only; inf where unreachable."""
    target_mask = np.zeros(navigable.shape, dtype=bool)
    if targets.dtype == bool:
        target_mask |= targets
    else:
        target_mask.flat[np.asarray(targets, dtype=np.int64)] = True
    return fmm_distance(navigable, target_mask & navigable, cell_m)
