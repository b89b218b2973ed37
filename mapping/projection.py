"""Ground projection: depth + intrinsics K + pose → egocentric top-down grids (L2M's input).

Conventions (batch-first, torch): depth (B, H, W) metres along the optical axis, 0 = invalid;
K (3, 3) or (B, 3, 3); labels (B, H, W) long category ids; poses (B, 3) x, y, yaw in the world.
The egocentric grid is ``size`` × ``size`` cells of ``cell_m`` with the agent at cell
(size/2, size/2) facing up (row 0 is farthest ahead). Spatial classes: 0 unknown, 1 occupied,
2 free. Points of the floor (below ``floor_band_m``) are free; points between it and
``agent_height_m`` are occupied; points above are ignored (the ceiling).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from mjnav.geometry import BODY, CAMERA_HEIGHT_M

UNKNOWN, OCCUPIED, FREE = 0, 1, 2


@dataclass
class ProjectionConfig:
    """The ground projection's settings (set by the tools from the simulator's camera; no YAML of its own)."""

    size: int = 64
    cell_m: float = 0.1
    camera_height_m: float = CAMERA_HEIGHT_M
    floor_band_m: float = 0.1  # points below this height are floor (free)
    agent_height_m: float = BODY.height_m  # points above this are ignored
    num_classes: int = 27


def backproject(depth: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """(B, H, W) depth → (B, H, W, 3) points in the agent frame: x forward, y left, z up from the
    camera (level camera). Invalid pixels (depth 0) give NaN."""
    b, h, w = depth.shape
    K = K.expand(b, 3, 3) if K.dim() == 3 else K.unsqueeze(0).expand(b, 3, 3)
    v, u = torch.meshgrid(
        torch.arange(h, dtype=depth.dtype), torch.arange(w, dtype=depth.dtype), indexing="ij"
    )
    u, v = u + 0.5, v + 0.5
    fx, fy = K[:, 0, 0].view(b, 1, 1), K[:, 1, 1].view(b, 1, 1)
    cx, cy = K[:, 0, 2].view(b, 1, 1), K[:, 1, 2].view(b, 1, 1)
    z = torch.where(depth > 0, depth, torch.full_like(depth, float("nan")))
    right = (u - cx) / fx * z
    down = (v - cy) / fy * z
    return torch.stack([z, -right, -down], -1)


def to_cells(
    points_xy: torch.Tensor, cfg: ProjectionConfig
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Agent-frame x (forward), y (left) → (row, col, inside) of the egocentric grid."""
    half = cfg.size // 2
    row = half - 1 - torch.floor(points_xy[..., 0] / cfg.cell_m).long()
    col = half - 1 - torch.floor(points_xy[..., 1] / cfg.cell_m).long()
    inside = (row >= 0) & (row < cfg.size) & (col >= 0) & (col < cfg.size)
    return row, col, inside


def project(
    depth: torch.Tensor | None,
    K: torch.Tensor | None,
    labels: torch.Tensor | None,
    cfg: ProjectionConfig,
    points: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One frame each → (counts (B, 3, S, S) of unknown/occupied/free hits per cell, semantic
    histogram (B, C, S, S)); ``points`` overrides the back-projection (agent frame, z up from
    the camera)."""
    pts = backproject(depth, K) if points is None else points
    b = pts.shape[0]
    pts = pts.reshape(b, -1, 3)
    owner = torch.arange(b).unsqueeze(1).expand(b, pts.shape[1])
    lab = None if labels is None else labels.reshape(b, -1)
    return _bin(
        pts.reshape(-1, 3), None if lab is None else lab.reshape(-1), owner.reshape(-1), b, cfg
    )


def _bin(
    pts: torch.Tensor,
    labels: torch.Tensor | None,
    owner: torch.Tensor,
    b: int,
    cfg: ProjectionConfig,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Points (N, 3) (agent frame, z up from the camera) of ``b`` grids, point k in grid
    ``owner[k]`` → (counts (b, 3, S, S), semantic histogram (b, C, S, S)); invalid points (NaN,
    above the agent) are dropped (:func:`_bin_visible` bins points known to be valid)."""
    height = pts[:, 2] + cfg.camera_height_m
    valid = torch.isfinite(height) & (height <= cfg.agent_height_m)
    row, col, inside = to_cells(torch.nan_to_num(pts[:, :2], nan=1e6), cfg)
    keep = valid & inside
    cls = torch.where(height < cfg.floor_band_m, FREE, OCCUPIED)
    s = cfg.size
    flat = (row * s + col).clamp(0, s * s - 1)
    # per-cell counts by bincount over (grid, class, cell) ids: exact, and several times faster
    # than index_put_ with accumulate on CPU
    bi = owner[keep]
    cell, nc = flat[keep], cfg.num_classes
    spatial = torch.bincount((bi * 3 + cls[keep]) * s * s + cell, minlength=b * 3 * s * s)
    if labels is not None:
        lab = labels.long()[keep]
        semantic = torch.bincount((bi * nc + lab) * s * s + cell, minlength=b * nc * s * s)
    else:
        semantic = torch.zeros(b * nc * s * s)
    spatial, semantic = spatial.float(), semantic.float()
    return spatial.view(b, 3, s, s), semantic.view(b, cfg.num_classes, s, s)


def relative_pose(from_pose: torch.Tensor, to_pose: torch.Tensor) -> torch.Tensor:
    """(B, 3): the pose ``from_pose`` expressed in the frame of ``to_pose`` (x, y, yaw)."""
    d = from_pose[:, :2] - to_pose[:, :2]
    c, s = torch.cos(to_pose[:, 2]), torch.sin(to_pose[:, 2])
    x = c * d[:, 0] + s * d[:, 1]
    y = -s * d[:, 0] + c * d[:, 1]
    return torch.stack([x, y, from_pose[:, 2] - to_pose[:, 2]], 1)


def transform_points(points: torch.Tensor, rel: torch.Tensor) -> torch.Tensor:
    """Agent-frame points (B, …, 3) of a past pose into the current frame (``rel`` (B, 3) from
    :func:`relative_pose`)."""
    shape = points.shape
    p = points.reshape(shape[0], -1, 3)
    c, s = torch.cos(rel[:, 2]).view(-1, 1), torch.sin(rel[:, 2]).view(-1, 1)
    x = c * p[..., 0] - s * p[..., 1] + rel[:, 0:1]
    y = s * p[..., 0] + c * p[..., 1] + rel[:, 1:2]
    return torch.stack([x, y, p[..., 2]], -1).reshape(shape)


def accumulated_projection(
    depth: torch.Tensor,
    K: torch.Tensor,
    labels: torch.Tensor | None,
    poses: torch.Tensor,
    cfg: ProjectionConfig,
    before: list[list[tuple]] | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """L2M's ``get_acc_proj_grid``: for a window (B, T, H, W) of frames and poses (B, T, 3), the
    projection at each step t accumulated over steps 0..t, in the egocentric frame of step t.
    ``before``: per window, the frames seen before it (:func:`visible_points`' (points, labels)
    and the pose, in order), which every step accumulates too — L2M's inputs count every view
    since the path's start.

    Returns spatial (B, T, 3, S, S) as one-hot-ish class maps (occupied wins over free, unknown
    where nothing was seen) and semantic (B, T, C, S, S) normalised class histograms.

    Each frame's points that can count are kept once (:func:`visible_points`) and every step
    re-bins them with the online mapper's :func:`projection_of_windows` — the same cells and
    counts as moving every pixel of frames 0..t and masking the invalid ones at each step, 2–3×
    faster (the test holds the two equal).
    """
    b, t = depth.shape[:2]
    frames = [
        visible_points(depth[:, k], K, None if labels is None else labels[:, k], cfg)
        for k in range(t)
    ]
    steps = [
        projection_of_windows(
            [
                (before[a] if before else [])
                + [(*frames[k][a], poses[a, k]) for k in range(now + 1)]
                for a in range(b)
            ],
            cfg,
        )
        for now in range(t)
    ]
    return torch.stack([s[0] for s in steps], 1), torch.stack([s[1] for s in steps], 1)


def visible_points(
    depth: torch.Tensor, K: torch.Tensor, labels: torch.Tensor | None, cfg: ProjectionConfig
) -> list[tuple[torch.Tensor, torch.Tensor | None]]:
    """Per frame of (B, H, W) depth: the camera points (P, 3) that can ever count in a
    projection (finite, not above the agent) and their labels (P,) — what an online mapper keeps
    of each step, so that later steps re-bin them without back-projecting again."""
    b = depth.shape[0]
    pts = backproject(depth, K).reshape(b, -1, 3)
    keep = torch.isfinite(pts).all(-1) & (pts[..., 2] + cfg.camera_height_m <= cfg.agent_height_m)
    lab = labels.reshape(b, -1) if labels is not None else None
    return [(pts[k][keep[k]], lab[k][keep[k]] if lab is not None else None) for k in range(b)]


def projection_of_points(
    frames: list[tuple[torch.Tensor, torch.Tensor | None]],
    poses: torch.Tensor,
    cfg: ProjectionConfig,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One agent's accumulated projection at its last step, (3, S, S) and (C, S, S), from the
    :func:`visible_points` of each step so far and their poses (T, 3): equal to the last step of
    :func:`accumulated_projection` over the same frames."""
    now = poses[-1:]
    moved = torch.cat(
        [
            transform_points(pts[None], relative_pose(poses[t : t + 1], now))[0]
            for t, (pts, _) in enumerate(frames)
        ]
    )
    labs = None if frames[0][1] is None else torch.cat([lab for _, lab in frames])[None]
    counts, hist = project(None, None, labs, cfg, points=moved[None])
    return spatial_classes(counts)[0], _normalised(hist)[0]


def projection_of_windows(
    windows: list[list[tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]]],
    cfg: ProjectionConfig,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`projection_of_points` of several agents at once: ``windows[a]`` is agent a's
    steps so far, each (visible points (P, 3), their labels (P,) or None, pose (3,)). Returns
    (A, 3, S, S) and (A, C, S, S), row a equal to agent a's :func:`projection_of_points`. One
    transform and one bincount for every point of every agent."""
    frames = [f for w in windows for f in w]
    poses = torch.stack([pose for *_, pose in frames])  # (F, 3)
    owner_of_frame = torch.repeat_interleave(
        torch.arange(len(windows)), torch.tensor([len(w) for w in windows])
    )
    last = torch.cumsum(torch.tensor([len(w) for w in windows]), 0) - 1
    rel = relative_pose(poses, poses[last][owner_of_frame])  # each frame in its agent's now
    cos, sin = torch.cos(rel[:, 2]).tolist(), torch.sin(rel[:, 2]).tolist()
    # each frame moved by its own rotation and offset (Python floats: float32 values, applied
    # as scalars — the same float32 products as per-point gathered tensors)
    xs, ys = [], []
    for (p, _, _), c, s, (dx, dy) in zip(frames, cos, sin, rel[:, :2].tolist(), strict=True):
        xs.append(p[:, 0] * c - p[:, 1] * s + dx)
        ys.append(p[:, 0] * s + p[:, 1] * c + dy)
    per_agent = torch.tensor([sum(len(p) for p, _, _ in w) for w in windows])
    owner = torch.repeat_interleave(torch.arange(len(windows)), per_agent)
    labs = None if frames[0][1] is None else torch.cat([lab for _, lab, _ in frames])
    z = torch.cat([p[:, 2] for p, _, _ in frames])
    spatial, hist = _bin_visible(torch.cat(xs), torch.cat(ys), z, labs, owner, len(windows), cfg)
    return spatial_classes(spatial), _normalised(hist)


def _bin_visible(x, y, z, labels, owner, b: int, cfg: ProjectionConfig):
    """:func:`_bin` of :func:`visible_points` moved into the current frame, as coordinate
    columns: the same cells and counts with fewer passes over the points — no stacked copy, and
    no mask: rows and columns are clamped to one cell beyond the grid, counted on a grid with a
    one-cell border, and the border dropped (boolean indexing and masked fills are the slowest
    passes on CPU)."""
    half, s, nc = cfg.size // 2, cfg.size, cfg.num_classes
    p = s + 2  # the padded grid's side
    p2 = p * p
    row = (half - torch.floor(x / cfg.cell_m).long()).clamp_(0, s + 1)  # padded: row + 1
    col = (half - torch.floor(y / cfg.cell_m).long()).clamp_(0, s + 1)
    cell = row.mul_(p).add_(col)
    # FREE = OCCUPIED + 1: below the floor band a point is free
    cls = (z + cfg.camera_height_m < cfg.floor_band_m).long().add_(OCCUPIED)
    spatial = torch.bincount((owner * 3).add_(cls).mul_(p2).add_(cell), minlength=b * 3 * p2)
    spatial = spatial.view(b, 3, p, p)[:, :, 1:-1, 1:-1].float()
    if labels is not None:
        idx = (owner * nc).add_(labels.long()).mul_(p2).add_(cell)
        semantic = torch.bincount(idx, minlength=b * nc * p2)
        semantic = semantic.view(b, nc, p, p)[:, :, 1:-1, 1:-1].float()
    else:
        semantic = torch.zeros(b, nc, s, s)
    return spatial, semantic


def _normalised(hist: torch.Tensor) -> torch.Tensor:
    """Class histograms (B, C, S, S) → per-cell class frequencies (zero where nothing fell)."""
    return hist / hist.sum(1, keepdim=True).clamp(min=1.0)


def spatial_classes(counts: torch.Tensor) -> torch.Tensor:
    """(B, 3, S, S) hit counts → (B, 3, S, S) one-hot {unknown, occupied, free}: a cell with any
    occupied hit is occupied, else free if any floor hit, else unknown."""
    occupied = counts[:, OCCUPIED] > 0
    free = (counts[:, FREE] > 0) & ~occupied
    unknown = ~(occupied | free)
    return torch.stack([unknown, occupied, free], 1).float()
