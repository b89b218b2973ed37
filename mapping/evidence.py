"""What an agent has observed, cell by cell of its global grid: the depth projection's floor and
obstacle points and the labels of the obstacle points, counted over the whole episode.

The L2M maps (:mod:`mapping.global_map`) hold predictions fused with observations; these counts
are the observations alone — what the planner may treat as known (an obstacle seen, a door seen
open) and what the own stop takes as evidence of a target (points of its class within reach).
Points follow :mod:`mapping.projection`: agent frame x forward, y left, z up from the camera;
below ``floor_band_m`` above the floor a point is floor, above ``agent_height_m`` it is ignored.
"""

from __future__ import annotations

from collections import deque

import torch

from mapping.projection import ProjectionConfig


class ObservationCounts:
    """One agent's counts on a global grid (rows = y, cols = x from ``origin``, cells of
    ``cell_m``): ``floor`` and ``obstacle`` points per cell (H, W) and ``labels`` (C, H, W), the
    obstacle points per class. ``max_range_m``: points farther from the camera are not counted
    (0: all)."""

    def __init__(
        self,
        shape: tuple[int, int],
        origin: tuple[float, float],
        cfg: ProjectionConfig,
        max_range_m: float = 0.0,
        recent: int = 0,
    ):
        self.shape, self.cfg, self.max_range_m = tuple(shape), cfg, max_range_m
        # ``recent`` > 0: also the label counts of the latest ``recent`` frames only (what the
        # own stop weighs: the calibration's windows hold as many steps)
        self.recent = recent
        self._frames: deque[torch.Tensor] = deque()
        self.origin = torch.tensor(origin, dtype=torch.float32)
        h, w = self.shape
        self.floor = torch.zeros(h * w, dtype=torch.int32)
        self.obstacle = torch.zeros(h * w, dtype=torch.int32)
        self.labels = torch.zeros(cfg.num_classes * h * w, dtype=torch.int32)
        self.recent_labels = torch.zeros(cfg.num_classes * h * w, dtype=torch.int32)

    def add(self, points: torch.Tensor, labels: torch.Tensor | None, pose: torch.Tensor) -> None:
        """One frame's :func:`~mapping.projection.visible_points` (P, 3) and their labels (P,)
        (or None) seen from ``pose`` (x, y, yaw)."""
        if self.max_range_m > 0:
            keep = points[:, :2].square().sum(1) <= self.max_range_m**2
            points = points[keep]
            labels = None if labels is None else labels[keep]
        c, s = torch.cos(pose[2]), torch.sin(pose[2])
        x = pose[0] + c * points[:, 0] - s * points[:, 1]
        y = pose[1] + s * points[:, 0] + c * points[:, 1]
        col = torch.floor((x - self.origin[0]) / self.cfg.cell_m).long()
        row = torch.floor((y - self.origin[1]) / self.cfg.cell_m).long()
        h, w = self.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        flat = row * w + col
        floor = points[:, 2] + self.cfg.camera_height_m < self.cfg.floor_band_m
        one = torch.ones(1, dtype=torch.int32)
        f = flat[inside & floor]
        self.floor.index_add_(0, f, one.expand(len(f)))
        above = inside & ~floor
        o = flat[above]
        self.obstacle.index_add_(0, o, one.expand(len(o)))
        if labels is not None:
            lab = labels[above].long().clamp(0, self.cfg.num_classes - 1)
            idx = lab * h * w + o
            self.labels.index_add_(0, idx, one.expand(len(o)))
            if self.recent > 0:
                self.recent_labels.index_add_(0, idx, one.expand(len(idx)))
                self._frames.append(idx)
                if len(self._frames) > self.recent:
                    old = self._frames.popleft()
                    self.recent_labels.index_add_(0, old, (-one).expand(len(old)))

    def observed(self) -> torch.Tensor:
        """(H, W) bool: cells any point fell in."""
        return (self.floor + self.obstacle > 0).view(self.shape)

    def obstacles(self) -> torch.Tensor:
        """(H, W) bool: cells with an obstacle point (as in the projection, occupied wins)."""
        return (self.obstacle > 0).view(self.shape)

    def label_counts(self, recent: bool = False) -> torch.Tensor:
        """(C, H, W) obstacle points per class (``recent``: of the latest ``recent`` frames)."""
        counts = self.recent_labels if recent else self.labels
        return counts.view(self.cfg.num_classes, *self.shape)


def with_observed_labels(
    mu: torch.Tensor, counts: ObservationCounts, prediction_points: float
) -> torch.Tensor:
    """Class probabilities ``mu`` (C, H, W) on ``counts``' grid, revised where the agent observed
    labelled points: in such a cell the mean of the Dirichlet posterior with ``mu`` as its prior,
    weighted as ``prediction_points`` points — (n_c + w μ_c) / (N + w) for N points of which n_c
    of class c. Few points leave the prediction's say; many make the cell what the camera saw,
    however sure the fused prediction was of something else (a weak ensemble's repeated Bayes
    fusion drives an observed target's μ to 1e-12). Elsewhere ``mu`` unchanged; a new tensor."""
    if prediction_points < 0:
        raise ValueError(f"prediction_points={prediction_points} must be >= 0")
    c, h, w = mu.shape
    if (c, h, w) != (counts.cfg.num_classes, *counts.shape):
        raise ValueError(
            f"μ of shape {tuple(mu.shape)} does not match the counts' grid "
            f"({counts.cfg.num_classes}, {h}, {w})"
        )
    # (a numpy copy: ≈ 2× faster than torch's clone on one thread; the map is called on every
    # step of every agent)
    out = torch.from_numpy(mu.contiguous().numpy().copy())
    cells = (counts.obstacle > 0).nonzero().squeeze(1)  # flat cells with above-floor points
    if len(cells) == 0:
        return out
    flat = out.view(c, h * w)
    n = counts.labels.view(c, h * w).index_select(1, cells).float()  # (C, K)
    prior = flat.index_select(1, cells)
    total = n.sum(0)
    revised = (n + prediction_points * prior) / (total + prediction_points)
    flat.index_copy_(1, cells, torch.where(total > 0, revised, prior))  # unlabelled: μ as is
    return out
