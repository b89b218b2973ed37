"""Global maps (eq. 2.5): egocentric predictions registered into geocentric grids with the
agent's pose. Class probabilities are multiplied in (a Bayes update, as L2M does), uncertainty is
averaged, and cells the agent observed get zero uncertainty.

Egocentric crops follow :mod:`mapping.projection` (S × S, ``cell_m``, agent at the centre facing
up). The global grid is rows = y, cols = x from ``origin`` (world x, y of its lower-left corner),
like the scene bundles' grids.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F


def ego_to_global_grid(
    pose: torch.Tensor, crop: int, cell_m: float, origin: torch.Tensor, shape: tuple[int, int]
) -> torch.Tensor:
    """Sampling grid (B, H, W, 2) for ``grid_sample`` that reads an egocentric crop (B, C, S, S)
    at every global cell (normalised crop coordinates; outside the crop → out of range).
    ``origin``: (2,) for every pose, or (B, 2) one grid origin per pose."""
    b = pose.shape[0]
    h, w = shape
    origin = origin.view(-1, 2)  # one origin for all, or one per pose
    ys = origin[:, 1:2] + (torch.arange(h, dtype=torch.float32) + 0.5) * cell_m  # (1|B, H)
    xs = origin[:, 0:1] + (torch.arange(w, dtype=torch.float32) + 0.5) * cell_m
    dx = xs.unsqueeze(1) - pose[:, 0].view(b, 1, 1)  # (B, 1, W)
    dy = ys.unsqueeze(2) - pose[:, 1].view(b, 1, 1)  # (B, H, 1)
    dx, dy = torch.broadcast_tensors(dx, dy)
    c, s = torch.cos(pose[:, 2]).view(b, 1, 1), torch.sin(pose[:, 2]).view(b, 1, 1)
    fwd = c * dx + s * dy  # agent frame: forward, left
    left = -s * dx + c * dy
    half = crop * cell_m / 2
    # crop column grows to the right (−left), row grows backwards (−forward)
    u = -left / half
    v = -fwd / half
    return torch.stack([u, v], -1)


def register(
    crop: torch.Tensor,
    pose: torch.Tensor,
    cell_m: float,
    origin: torch.Tensor,
    shape: tuple[int, int],
) -> tuple[torch.Tensor, torch.Tensor]:
    """Egocentric crops (B, C, S, S) → global (B, C, H, W) by bilinear sampling, and the mask of
    global cells the crop covers (B, H, W)."""
    grid = ego_to_global_grid(pose, crop.shape[-1], cell_m, origin, shape)
    out = F.grid_sample(crop, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    inside = (grid.abs() <= 1 - 1e-6).all(-1)
    return out, inside


def global_to_ego(
    global_map: torch.Tensor, pose: torch.Tensor, crop: int, cell_m: float, origin: torch.Tensor
) -> torch.Tensor:
    """The egocentric crop (B, C, S, S) of global maps (B, C, H, W) at ``pose`` (B, 3)."""
    b = pose.shape[0]
    h, w = global_map.shape[-2:]
    r = (torch.arange(crop, dtype=torch.float32) + 0.5 - crop / 2) * cell_m  # crop row/col offsets
    rows, cols = torch.meshgrid(r, r, indexing="ij")
    fwd, left = -rows, -cols
    c, s = torch.cos(pose[:, 2]).view(b, 1, 1), torch.sin(pose[:, 2]).view(b, 1, 1)
    x = pose[:, 0].view(b, 1, 1) + c * fwd - s * left
    y = pose[:, 1].view(b, 1, 1) + s * fwd + c * left
    u = (x - origin[0]) / (w * cell_m) * 2 - 1
    v = (y - origin[1]) / (h * cell_m) * 2 - 1
    return F.grid_sample(
        global_map,
        torch.stack([u, v], -1),
        mode="bilinear",
        padding_mode="zeros",
        align_corners=False,
    )


class GlobalMaps:
    """Running global occupancy, semantic and uncertainty maps of B agents."""

    def __init__(
        self,
        batch: int,
        num_classes: int,
        shape: tuple[int, int],
        origin: tuple[float, float],
        cell_m: float = 0.1,
    ):
        self.shape, self.cell_m = shape, cell_m
        self.origin = torch.tensor(origin, dtype=torch.float32)
        self.semantic = torch.full((batch, num_classes, *shape), 1.0 / num_classes)
        self.occupancy = torch.full((batch, 3, *shape), 1.0 / 3)
        self.uncertainty = torch.zeros(batch, num_classes, *shape)
        self.seen = torch.zeros(batch, *shape, dtype=torch.bool)  # covered by some crop
        self.observed = torch.zeros(batch, *shape, dtype=torch.bool)  # in some projection

    def update(
        self,
        pose: torch.Tensor,
        occupancy: torch.Tensor,
        semantic: torch.Tensor,
        variance: torch.Tensor,
        observed: torch.Tensor,
    ) -> None:
        """Register one step's egocentric predictions (1, C, S, S) and the crop's observed cells
        (1, S, S) at ``pose`` (1, 3) into this (one agent's) map; only the cells the crop can
        cover are touched. Several agents' maps at once: :func:`update_many`."""
        if self.occupancy.shape[0] != 1:
            raise ValueError("GlobalMaps.update takes one agent's map; use update_many for several")
        update_many([self], pose, occupancy, semantic, variance, observed)


def update_many(
    maps: list[GlobalMaps],
    pose: torch.Tensor,
    occupancy: torch.Tensor,
    semantic: torch.Tensor,
    variance: torch.Tensor,
    observed: torch.Tensor,
) -> list[tuple[int, int, int, int] | None]:
    """:meth:`GlobalMaps.update` for several agents' maps at once (maps of one agent each, of
    any shapes): row a of the (A, …) inputs goes into ``maps[a]``. The crops are registered
    into equal windows around each pose in one sampling call, fused with the maps' cells in
    one pass, and written back where the windows overlap the maps. Returns per map the box of
    cells written (row0, row1, col0, col1; ends exclusive), None where the window missed it."""
    if not maps:
        return []
    cell_m = maps[0].cell_m
    crop = occupancy.shape[-1]
    nc, no = semantic.shape[1], occupancy.shape[1]
    reach = crop * cell_m / 2 * 2**0.5 + cell_m
    n = int(np.ceil(2 * reach / cell_m)) + 1
    origins = torch.stack([m.origin for m in maps])
    lo = torch.floor((pose[:, :2] - reach - origins) / cell_m).long()  # (A, 2) x, y cells
    win_origin = origins + lo.float() * cell_m
    grid = ego_to_global_grid(pose, crop, cell_m, win_origin, (n, n))
    stacked = torch.cat([occupancy, semantic, variance, observed.float().unsqueeze(1)], 1)
    reg = F.grid_sample(stacked, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    inside = (grid.abs() <= 1 - 1e-6).all(-1)
    occ, sem = reg[:, :no], reg[:, no : no + nc]
    var, obs = reg[:, no + nc : no + 2 * nc], reg[:, -1]
    a = len(maps)
    o_old = torch.full((a, no, n, n), 1.0 / no)
    s_old = torch.full((a, nc, n, n), 1.0 / nc)
    u_old = torch.zeros(a, nc, n, n)
    seen = torch.zeros(a, n, n, dtype=torch.bool)
    spans = []
    for k, m in enumerate(maps):  # the windows' overlaps with the maps
        h, w = m.shape
        r0, c0 = int(lo[k, 1]), int(lo[k, 0])
        rows = slice(max(r0, 0), min(r0 + n, h))
        cols = slice(max(c0, 0), min(c0 + n, w))
        if rows.start >= rows.stop or cols.start >= cols.stop:
            spans.append(None)
            continue
        wr = slice(rows.start - r0, rows.stop - r0)
        wc = slice(cols.start - c0, cols.stop - c0)
        spans.append((rows, cols, wr, wc))
        o_old[k, :, wr, wc] = m.occupancy[0, :, rows, cols]
        s_old[k, :, wr, wc] = m.semantic[0, :, rows, cols]
        u_old[k, :, wr, wc] = m.uncertainty[0, :, rows, cols]
        seen[k, wr, wc] = m.seen[0, rows, cols]
    # fused in place on the registered window (its buffers are not needed afterwards); masks
    # select by multiplying with exact 0 / 1 (x·1 + y·0 = x for finite values: bit-identical to
    # torch.where, which is ≈ 8× slower here with a mask broadcast over the channels)
    msk = inside.unsqueeze(1).float()
    o_new = _select(msk, _bayes(o_old, occ, inplace=True), o_old)
    s_new = _select(msk, _bayes(s_old, sem, inplace=True), s_old)
    # uncertainty: the crop's variance where a cell is first covered, the mean of old and new
    # where it was covered before ((v + v) / 2 = v exactly), zero where the crop observed it
    var = var.add_(_select(seen.unsqueeze(1).float(), u_old, var)).mul_(0.5)
    u_new = _select(msk, var, u_old).mul_((obs.unsqueeze(1) <= 0.5).float())
    seen_new = seen | inside
    for k, m in enumerate(maps):
        if spans[k] is None:
            continue
        rows, cols, wr, wc = spans[k]
        m.occupancy[0, :, rows, cols] = o_new[k, :, wr, wc]
        m.semantic[0, :, rows, cols] = s_new[k, :, wr, wc]
        m.uncertainty[0, :, rows, cols] = u_new[k, :, wr, wc]
        m.seen[0, rows, cols] = seen_new[k, wr, wc]
        m.observed[0, rows, cols] |= obs[k, wr, wc] > 0.5
    return [
        None if sp is None else (sp[0].start, sp[0].stop, sp[1].start, sp[1].stop) for sp in spans
    ]


def _select(mask: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``torch.where(mask > 0, a, b)`` for a float 0 / 1 ``mask`` and finite ``a``, ``b``."""
    return (a * mask).addcmul_(b, 1.0 - mask)


def _bayes(
    prior: torch.Tensor, likelihood: torch.Tensor, eps: float = 1e-4, inplace: bool = False
) -> torch.Tensor:
    """Posterior ∝ prior × likelihood over dim 1; ``inplace`` writes it into ``likelihood``."""
    post = (likelihood.clamp_(min=eps) if inplace else likelihood.clamp(min=eps)).mul_(prior)
    return post.div_(post.sum(1, keepdim=True).clamp_(min=1e-12))
