"""Goal selection with uncertainty (L2M eq. 2.6–2.8; the thesis's multi-object objective eq. 3.3).

Maps are (C, H, W) arrays in the global grid: ``mu`` the ensemble's mean class probabilities,
``sigma`` their standard deviation. Positions are grid cells (row, col); distances in cells.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mjnav.geometry import wrap_angle


class PolicyConfigError(ValueError):
    """A goal-selection parameter out of range."""


@dataclass
class GoalConfig:
    """Schema of ``conf/policy/goals.yaml`` (L2M's defaults where the thesis gives none)."""

    alpha0: float = 2.0  # > 1: later nodes of a path count less
    alpha1: float = 0.1  # weight of σ in the upper confidence bound
    alpha2: float = 0.01  # weight of the Euclidean leg length (per cell)
    k: int = 3  # candidate locations per class
    min_score: float = 0.0  # candidates below this UCB are ignored
    # an instance is a blob of cells scoring at least this share of the class's best cell: the
    # map's most likely places for a class, however unsure the map is (L2M takes the arg max)
    relative_score: float = 0.5
    replan_every: int = 20

    def validate(self) -> None:
        if self.alpha0 <= 1:
            raise PolicyConfigError(
                f"policy.alpha0={self.alpha0} must be > 1 (later targets weigh less)"
            )
        if self.k < 1:
            raise PolicyConfigError(f"policy.k={self.k} must be >= 1")


@dataclass
class Candidate:
    category: int
    cell: tuple[int, int]
    mu: float
    sigma: float

    def ucb(self, alpha1: float) -> float:
        return self.mu + alpha1 * self.sigma


def ucb_map(mu: np.ndarray, sigma: np.ndarray, alpha1: float) -> np.ndarray:
    """μ + α1 σ per class and cell (the upper bound of eq. 2.7)."""
    return mu + alpha1 * sigma


def top_k_instances(
    score: np.ndarray,
    mu: np.ndarray,
    sigma: np.ndarray,
    category: int,
    k: int,
    min_score: float,
    relative_score: float = 0.0,
) -> list[Candidate]:
    """The k best *distinct instances* of one class: connected blobs of cells scoring at least
    ``min_score`` (not k neighbouring cells of one blob), ranked by their best score, each placed
    at its score-weighted centre (or its best cell, where the centre falls outside the blob)."""
    top = float(score.max()) if score.size else 0.0
    if top <= 0:
        return []
    mask = score >= max(min_score, relative_score * top, 1e-12)
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=int))
    if n == 0:
        return []
    index = np.arange(1, n + 1)
    peaks = ndimage.maximum(score, labels, index)
    centres = ndimage.center_of_mass(score, labels, index)
    best_cells = ndimage.maximum_position(score, labels, index)
    out = []
    for i in np.argsort(-np.asarray(peaks), kind="stable")[:k]:
        cell = tuple(int(round(v)) for v in centres[i])
        if labels[cell] != i + 1:
            cell = tuple(int(v) for v in best_cells[i])
        out.append(Candidate(category, cell, float(mu[cell]), float(sigma[cell])))
    return out


def visiting_order(start: np.ndarray, nodes: list[Candidate]) -> list[Candidate]:
    """The order of ``nodes`` with the shortest straight-line path from ``start`` (thesis
    3.2.1)."""
    best, best_len = list(nodes), np.inf
    for perm in itertools.permutations(nodes):
        pts = [np.asarray(start, float)] + [np.asarray(c.cell, float) for c in perm]
        length = sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True))
        if length < best_len:
            best, best_len = list(perm), length
    return best


def path_score(start: np.ndarray, path: list[Candidate], cfg: GoalConfig) -> float:
    """Eq. 3.3 with node 0 the agent: Σ_j α0^−(j−1) (μ_j + α1 σ_j − α2 d_{j−1,j})."""
    total, prev = 0.0, np.asarray(start, float)
    for j, c in enumerate(path, start=1):
        here = np.asarray(c.cell, float)
        total += cfg.alpha0 ** (-(j - 1)) * (
            c.ucb(cfg.alpha1) - cfg.alpha2 * np.linalg.norm(here - prev)
        )
        prev = here
    return float(total)


def select_path(
    start: tuple[int, int],
    mu: np.ndarray,
    sigma: np.ndarray,
    targets: list[int],
    cfg: GoalConfig,
    traversable: Callable[[tuple[int, int], tuple[int, int]], bool] | None = None,
) -> list[Candidate]:
    """The best path through one candidate per remaining target class (eq. 3.3): top-k instances
    per class, every combination ordered by its shortest straight-line tour, paths with an
    untraversable leg dropped. Empty when no class has a candidate."""
    cfg.validate()
    score = ucb_map(mu, sigma, cfg.alpha1)
    per_class = [
        top_k_instances(score[c], mu[c], sigma[c], c, cfg.k, cfg.min_score, cfg.relative_score)
        for c in targets
    ]
    per_class = [cands for cands in per_class if cands]
    best, best_score = [], -np.inf
    for combo in itertools.product(*per_class):
        path = visiting_order(np.asarray(start), list(combo))
        if traversable is not None:
            legs = zip([start] + [c.cell for c in path[:-1]], [c.cell for c in path], strict=True)
            if not all(traversable(a, b) for a, b in legs):
                continue
        s = path_score(np.asarray(start), path, cfg)
        if s > best_score:
            best, best_score = path, s
    return best


def select_greedy(
    start: tuple[int, int], mu: np.ndarray, sigma: np.ndarray, targets: list[int], cfg: GoalConfig
) -> list[Candidate]:
    """Baseline: L2M's single-object policy applied to the targets one by one — the candidate
    with the best μ + α1σ − α2·d over all remaining classes, alone (no look-ahead)."""
    cfg.validate()
    score = ucb_map(mu, sigma, cfg.alpha1)
    best, best_score = [], -np.inf
    for c in targets:
        for cand in top_k_instances(
            score[c], mu[c], sigma[c], c, cfg.k, cfg.min_score, cfg.relative_score
        ):
            s = cand.ucb(cfg.alpha1) - cfg.alpha2 * float(
                np.linalg.norm(np.subtract(cand.cell, start))
            )
            if s > best_score:
                best, best_score = [cand], s
    return best


def frontier_cells(free: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """(K, 2) cells of observed free space next to unknown space."""
    near_unknown = ndimage.binary_dilation(unknown, structure=np.ones((3, 3), dtype=bool))
    return np.argwhere(free & near_unknown)


def select_frontier(
    start: tuple[int, int],
    free: np.ndarray,
    unknown: np.ndarray,
    min_distance_cells: int = 10,
    yaw: float | None = None,
    turn_cost_cells: float = 10.0,
) -> tuple[int, int] | None:
    """Baseline without prediction: the nearest frontier cell at least ``min_distance_cells``
    away (closer ones are explored by getting there); with ``yaw`` (rad, 0 = +col, π/2 = +row)
    turning to face it costs up to ``turn_cost_cells`` more, so the agent keeps going rather
    than swinging round to a frontier just behind it. None when the map has no frontier."""
    cells = frontier_cells(free, unknown)
    if len(cells) == 0:
        return None
    delta = cells - np.asarray(start)
    d = np.linalg.norm(delta, axis=1)
    cost = d.copy()
    if yaw is not None:
        turn = np.abs(wrap_angle(np.arctan2(delta[:, 0], delta[:, 1]) - yaw))
        cost = cost + turn_cost_cells * turn / np.pi
    far = d >= min_distance_cells
    pick = cells[far][np.argmin(cost[far])] if far.any() else cells[np.argmin(d)]
    return int(pick[0]), int(pick[1])
