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

import numpy as np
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

    def add(
        self, points: torch.Tensor, labels: torch.Tensor | None, pose: torch.Tensor
    ) -> tuple[int, int, int, int] | None:
        """One frame's :func:`~mapping.projection.visible_points` (P, 3) and their labels (P,)
        (or None) seen from ``pose`` (x, y, yaw). Returns the bounding box (row0, row1, col0,
        col1; ends exclusive) of the cells whose obstacle and label counts changed, or None."""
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
        box = None
        if len(o):  # rows from the flat cells' extremes, columns from theirs modulo the width
            lo, hi = torch.aminmax(o)
            c0, c1 = torch.aminmax(o % w)
            box = (int(lo) // w, int(hi) // w + 1, int(c0), int(c1) + 1)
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
        return box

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


def check_prediction_points(value: float | None) -> None:
    """Refuse a negative prediction weight (None: μ is not revised)."""
    if value is not None and value < 0:
        raise ValueError(f"prediction_points={value} must be >= 0 (or null: μ as fused)")


def with_observed_labels(
    mu: torch.Tensor,
    counts: ObservationCounts,
    prediction_points: float,
    region: tuple[slice, slice] | None = None,
) -> torch.Tensor:
    """Class probabilities ``mu`` (C, H, W) on ``counts``' grid, revised where the agent observed
    labelled points: in such a cell the mean of the Dirichlet posterior with ``mu`` as its prior,
    weighted as ``prediction_points`` points — (n_c + w μ_c) / (N + w) for N points of which n_c
    of class c. Few points leave the prediction's say; many make the cell what the camera saw,
    however sure the fused prediction was of something else (a weak ensemble's repeated Bayes
    fusion drives an observed target's μ to 1e-12). Elsewhere ``mu`` unchanged; a new tensor.
    ``region`` (rows, cols slices of the grid): ``mu`` is that part of the grid (C, h, w) and
    so is the result — a cell's revision depends on its own μ and counts only, so a map kept
    revised is brought up to date by revising the cells that changed (:class:`RevisedMu`)."""
    check_prediction_points(prediction_points)
    c, h, w = mu.shape
    gh, gw = counts.shape
    rows, cols = region if region is not None else (slice(0, gh), slice(0, gw))
    rows, cols = slice(*rows.indices(gh)[:2]), slice(*cols.indices(gw)[:2])
    if (c, h, w) != (counts.cfg.num_classes, rows.stop - rows.start, cols.stop - cols.start):
        raise ValueError(
            f"μ of shape {tuple(mu.shape)} does not match the counts' grid "
            f"({counts.cfg.num_classes}, {gh}, {gw})"
            + (
                f" at rows {rows.start}:{rows.stop}, cols {cols.start}:{cols.stop}"
                if region
                else ""
            )
        )
    # (a numpy copy: ≈ 2× faster than torch's clone on one thread)
    out = torch.from_numpy(np.array(mu.numpy(), order="C", copy=True))
    obstacle = counts.obstacle.view(gh, gw)[rows, cols]
    cells = (obstacle > 0).flatten().nonzero().squeeze(1)  # cells with above-floor points
    if len(cells) == 0:
        return out
    flat = out.view(c, h * w)
    labels = counts.labels.view(c, gh, gw)[:, rows, cols].reshape(c, h * w)
    n = labels.index_select(1, cells).float()  # (C, K)
    prior = flat.index_select(1, cells)
    total = n.sum(0)
    revised = (n + prediction_points * prior) / (total + prediction_points)
    flat.index_copy_(1, cells, torch.where(total > 0, revised, prior))  # unlabelled: μ as is
    return out


class RevisedMu:
    """:func:`with_observed_labels` of one agent's μ kept up to date: ``mark`` the boxes of cells
    whose μ or counts changed, ``get`` revises only those (what the full computation gives, at
    the cost of the changed window instead of the whole map on every step)."""

    def __init__(self, prediction_points: float):
        self.prediction_points = prediction_points
        self.mu: torch.Tensor | None = None
        self._box: list[int] | None = None  # row0, row1, col0, col1 changed since the last get

    def mark(self, box: tuple[int, int, int, int] | None) -> None:
        if box is None:
            return
        if self._box is None:
            self._box = list(box)
        else:
            b = self._box
            b[0], b[1] = min(b[0], box[0]), max(b[1], box[1])
            b[2], b[3] = min(b[2], box[2]), max(b[3], box[3])

    def get(self, mu: torch.Tensor, counts: ObservationCounts) -> torch.Tensor:
        """The revised μ (C, H, W); the same tensor from call to call, updated in place."""
        if self.mu is None or self.mu.shape != mu.shape:
            self.mu, self._box = with_observed_labels(mu, counts, self.prediction_points), None
        elif self._box is not None:
            r0, r1, c0, c1 = self._box
            h, w = counts.shape
            region = (slice(max(r0, 0), min(r1, h)), slice(max(c0, 0), min(c1, w)))
            if region[0].start < region[0].stop and region[1].start < region[1].stop:
                self.mu[:, region[0], region[1]] = with_observed_labels(
                    mu[:, region[0], region[1]], counts, self.prediction_points, region
                )
            self._box = None
        return self.mu
