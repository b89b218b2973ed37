"""Goal selection with uncertainty (L2M eq. 2.6–2.8; the thesis's multi-object objective eq. 3.3).

Maps are (C, H, W) arrays in the global grid: ``mu`` the ensemble's mean class probabilities,
``sigma`` their standard deviation. Positions are grid cells (row, col).

Two ways to measure eq. 3.3's legs (``GoalConfig.legs``):

- ``geodesic`` (default): on the map the agent has (:class:`TravelMap`: where its centre fits,
  and what each metre costs), by fast marching — one field per candidate instance of all classes
  but one, plus one from the agent; a leg ends where the agent would stand to reach the instance
  (within ``approach_m`` of it). Candidates the agent cannot reach and combinations with an
  untraversable leg are dropped (the thesis: "untraversable paths discarded"); candidates that
  score alike are ranked by distance, and so are paths. The route's length counts in full
  (``discount_legs``: as eq. 3.3 writes it, later legs discounted by α0).
- ``euclidean``: the thesis's exact policy — straight-line legs and visiting order, top-k by
  score alone, no traversability check.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from mjnav.geometry import fmm_distance, wrap_angle

LEGS = ("geodesic", "euclidean")
# what a candidate scores: the upper confidence bound μ + α1σ (eq. 2.7; α1 = 0: the mean
# alone), or σ alone (exploration by the ensemble's uncertainty, an ablation)
OBJECTIVES = ("ucb", "sigma")


class PolicyConfigError(ValueError):
    """A goal-selection parameter out of range."""


@dataclass
class GoalConfig:
    """Schema of ``agent.goals`` in ``conf/evaluate.yaml`` (L2M's defaults where the thesis gives none)."""

    alpha0: float = 2.0  # > 1: later nodes of a path count less
    alpha1: float = 0.1  # weight of σ in the upper confidence bound (0: the mean alone)
    objective: str = "ucb"  # ucb: μ + α1σ; sigma: σ alone (OBJECTIVES)
    alpha2: float = 0.01  # weight of the Euclidean leg length (per cell)
    k: int = 3  # candidate locations per class
    min_score: float = 0.0  # candidates below this UCB are ignored
    # an instance is a blob of cells scoring at least this share of the class's best cell: the
    # map's most likely places for a class, however unsure the map is (L2M takes the arg max)
    relative_score: float = 0.5
    replan_every: int = 20
    legs: str = "geodesic"  # geodesic | euclidean (the thesis's; see the module docstring)
    # candidates whose scores differ by less than this are ties (ranked by distance)
    tie_tolerance: float = 0.02
    # hysteresis: a new path replaces the one being followed only if its eq. 3.3 score is higher
    # by this much (0.1 ≈ 10 cells of α2-weighted leg, or 0.1 of μ)
    switch_margin: float = 0.1
    # geodesic legs end within this distance of an instance (where the agent stands to reach it;
    # the own stop counts a target within 0.9 m)
    approach_m: float = 0.9
    # geodesic legs: eq. 3.3 discounts each node's term, its leg included; mjnav discounts the
    # nodes' μ + α1σ only and counts the route's length in full (a later leg is walked all the
    # same). true: the discounted legs of eq. 3.3 as written (the euclidean policy always is)
    discount_legs: bool = False
    # geodesic legs: candidates need μ + α1σ of at least this; where no class has one (a map
    # that predicts its prior everywhere: 1/27 ≈ 0.04) the agent explores the nearest frontier
    explore_below: float = 0.15

    def value(self, mu, sigma):
        """A candidate's (or a map's, elementwise) score by ``objective``: μ + α1σ, or σ."""
        return sigma if self.objective == "sigma" else ucb_map(mu, sigma, self.alpha1)

    def validate(self) -> None:
        if self.objective not in OBJECTIVES:
            raise PolicyConfigError(
                f"policy.goals.objective={self.objective!r}: use one of {', '.join(OBJECTIVES)}"
            )
        if self.alpha1 < 0:
            raise PolicyConfigError(f"policy.goals.alpha1={self.alpha1} must be >= 0")
        if self.legs not in LEGS:
            raise PolicyConfigError(
                f"policy.goals.legs={self.legs!r}: use one of {', '.join(LEGS)}"
            )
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
    # the instance's cells (K, 2) on the map's grid: its blob (geodesic legs start and end
    # near it, hysteresis recognises it again); None: the cell alone
    cells: np.ndarray | None = field(default=None, repr=False)
    score: float = 0.0  # its best cell's μ + α1σ (the ranking)


def ucb_map(mu: np.ndarray, sigma: np.ndarray, alpha1: float) -> np.ndarray:
    """μ + α1 σ per class and cell (the upper bound of eq. 2.7)."""
    return mu + alpha1 * sigma


def instances(
    score: np.ndarray,
    mu: np.ndarray,
    sigma: np.ndarray,
    category: int,
    min_score: float,
    relative_score: float = 0.0,
) -> list[Candidate]:
    """Every *distinct instance* of one class: connected blobs of cells scoring at least
    ``min_score`` and ``relative_score`` × the class's best score (not neighbouring cells of one
    blob), ranked by their best score (stable: raster order among equals), each placed at its
    score-weighted centre (or its best cell, where the centre falls outside the blob)."""
    top = float(score.max()) if score.size else 0.0
    if top <= 0:
        return []
    mask = score >= max(min_score, relative_score * top, 1e-12)
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=int))
    if n == 0:
        return []
    # per blob, on its bounding box (the whole-grid label statistics sort every cell)
    blobs = []
    for i, sl in enumerate(ndimage.find_objects(labels)):
        own = labels[sl] == i + 1
        cells = np.argwhere(own)
        vals = score[sl][own]
        best = int(np.argmax(vals))  # the first best cell in raster order
        w = vals.sum()
        centre = (cells * vals[:, None]).sum(0) / w if w > 0 else cells[best].astype(float)
        off = np.array([sl[0].start, sl[1].start])
        blobs.append((float(vals[best]), centre + off, tuple(cells[best] + off), cells + off))
    out = []
    for i in np.argsort(-np.asarray([b[0] for b in blobs]), kind="stable"):
        peak, centre, best_cell, cells = blobs[i]
        cell = tuple(int(round(v)) for v in centre)
        if labels[cell] != i + 1:
            cell = tuple(int(v) for v in best_cell)
        out.append(Candidate(category, cell, float(mu[cell]), float(sigma[cell]), cells, peak))
    return out


def top_k_instances(
    score: np.ndarray,
    mu: np.ndarray,
    sigma: np.ndarray,
    category: int,
    k: int,
    min_score: float,
    relative_score: float = 0.0,
) -> list[Candidate]:
    """The k best :func:`instances` by score alone (the thesis's ranking)."""
    return instances(score, mu, sigma, category, min_score, relative_score)[:k]


def rank_by_distance(
    cands: list[Candidate], distance: list[float], k: int, tie_tolerance: float
) -> list[tuple[Candidate, float]]:
    """The k best of ``cands`` (ranked by score, as :func:`instances` returns them) with their
    ``distance``: a run of candidates scoring within ``tie_tolerance`` of the run's best is
    ranked nearest first; unreachable ones (inf) are dropped."""
    pairs = [(c, d) for c, d in zip(cands, distance, strict=True) if np.isfinite(d)]
    pairs.sort(key=lambda p: -p[0].score)  # stable: ties keep their order until ranked below
    out: list[tuple[Candidate, float]] = []
    i = 0
    while i < len(pairs) and len(out) < k:
        j = i
        while j < len(pairs) and pairs[i][0].score - pairs[j][0].score <= tie_tolerance:
            j += 1
        out.extend(sorted(pairs[i:j], key=lambda p: p[1]))
        i = j
    return out[:k]


@dataclass
class Region:
    """Cells of a grid of ``shape``, kept as the mask of a crop at (``r0``, ``c0``)."""

    r0: int
    c0: int
    mask: np.ndarray
    shape: tuple[int, int]

    def min_of(self, field: np.ndarray) -> float:
        """The lowest value of ``field`` on the region's cells (inf if it has none)."""
        h, w = self.mask.shape
        vals = field[self.r0 : self.r0 + h, self.c0 : self.c0 + w][self.mask]
        return float(vals.min()) if vals.size else np.inf

    def full(self) -> np.ndarray:
        out = np.zeros(self.shape, bool)
        h, w = self.mask.shape
        out[self.r0 : self.r0 + h, self.c0 : self.c0 + w] = self.mask
        return out


@dataclass
class TravelMap:
    """The map geodesic legs are measured on: ``passable`` (H, W) bool — where the agent's centre
    fits — on the semantic map's grid (cells of ``cell_m``), and ``cost`` (H, W) ≥ 1: what a
    metre through each cell counts (None: 1 everywhere; the planner makes unobserved cells and
    predicted obstacles dearer)."""

    passable: np.ndarray
    cell_m: float
    cost: np.ndarray | None = None
    # (H, W) bool free space (not shrunk): distances to an instance are measured through it, so
    # the far side of a wall is not near; None: straight lines
    space: np.ndarray | None = None

    def field(self, sources: np.ndarray) -> np.ndarray:
        """Cost (m) from the ``sources`` cells (bool (H, W)) to every cell; inf: unreachable."""
        speed = None if self.cost is None else 1.0 / self.cost
        return fmm_distance(self.passable, sources, self.cell_m, order=1, speed=speed)

    def near(self, cand: Candidate, approach_m: float, exact: bool = True) -> Region:
        """The passable cells within ``approach_m`` (through ``space``; ``exact=False`` or no
        ``space``: straight lines) of the instance's cells: where the agent stands when it
        reaches it (empty if none)."""
        cells = cand.cells if cand.cells is not None else np.asarray([cand.cell])
        pad = int(np.ceil(approach_m / self.cell_m)) + 1
        h, w = self.passable.shape
        r0, c0 = np.maximum(cells.min(0) - pad, 0)
        r1, c1 = np.minimum(cells.max(0) + pad + 1, (h, w))
        blob = np.zeros((r1 - r0, c1 - c0), bool)
        blob[cells[:, 0] - r0, cells[:, 1] - c0] = True
        if self.space is None or not exact:
            dist = ndimage.distance_transform_edt(~blob) * self.cell_m
        else:
            dist = fmm_distance(self.space[r0:r1, c0:c1], blob, self.cell_m)
        mask = (dist <= approach_m) & self.passable[r0:r1, c0:c1]
        return Region(int(r0), int(c0), mask, (h, w))

    def snap(self, cell: tuple[int, int], radius_m: float = 0.5) -> tuple[int, int] | None:
        """The passable cell nearest to ``cell`` within ``radius_m`` (the agent's own cell may
        lie in an obstacle's margin); None when there is none."""
        if self.passable[cell]:
            return cell
        k = int(np.ceil(radius_m / self.cell_m))
        r0, c0 = max(cell[0] - k, 0), max(cell[1] - k, 0)
        patch = np.argwhere(self.passable[r0 : cell[0] + k + 1, c0 : cell[1] + k + 1])
        if len(patch) == 0:
            return None
        best = patch[np.argmin(((patch + [r0, c0] - np.asarray(cell)) ** 2).sum(1))]
        return int(best[0] + r0), int(best[1] + c0)


def _same_instance(a: Candidate, b: Candidate, cell_tolerance: int = 5) -> bool:
    """Whether candidate ``b`` (of a new plan) is the instance ``a`` (of the last one) again."""
    if a.category != b.category:
        return False
    if b.cells is not None and (np.abs(b.cells - np.asarray(a.cell)).max(1) == 0).any():
        return True
    return bool(np.abs(np.subtract(a.cell, b.cell)).max() <= cell_tolerance)


def _reachable_candidates(
    per_class: list[list[Candidate]], from_start: np.ndarray, travel: TravelMap, cfg: GoalConfig
) -> list[list[tuple[Candidate, Region]]]:
    """Per class, its k best candidates the agent can reach, with their approach regions: every
    candidate ranked by its straight-line approach region (cheap), the k kept measured through
    free space (not through a wall); classes with none are left out."""
    ranked = []
    for cands in per_class:
        rough = [travel.near(c, cfg.approach_m, exact=False).min_of(from_start) for c in cands]
        kept = []
        for c, _ in rank_by_distance(cands, rough, len(cands), cfg.tie_tolerance):
            near = travel.near(c, cfg.approach_m)
            if np.isfinite(near.min_of(from_start)):
                kept.append((c, near))
            if len(kept) == cfg.k:
                break
        if kept:
            ranked.append(kept)
    return ranked


def geodesic_paths(
    start: tuple[int, int],
    per_class: list[list[Candidate]],
    travel: TravelMap,
    cfg: GoalConfig,
) -> list[tuple[float, float, list[Candidate]]]:
    """Every combination of one candidate per class, in its shortest geodesic visiting order:
    (eq. 3.3 score, route length m, path), untraversable ones left out. Candidates are
    re-ranked first (:func:`rank_by_distance`: the k best, ties nearest first, unreachable ones
    dropped); classes with no reachable candidate are left out of the combinations. One field
    from the agent and one per candidate of every class but the one with the most candidates:
    every leg touches a class with a field (legs are symmetric)."""
    s = travel.snap(start)
    if s is None:
        return []
    src = np.zeros(travel.passable.shape, bool)
    src[s] = True
    from_start = travel.field(src)

    def reach(fld: np.ndarray, near: Region) -> float:
        return near.min_of(fld)

    ranked = _reachable_candidates(per_class, from_start, travel, cfg)
    if not ranked:
        return []
    # fields from the candidates of every class but the one with the most candidates
    spoke = int(np.argmax([len(r) for r in ranked]))
    fields = {
        id(c): travel.field(near.full())
        for ci, r in enumerate(ranked)
        if ci != spoke
        for c, near in r
    }
    leg_cache: dict[tuple[int, int], float] = {}

    def leg(a: tuple[Candidate, Region], b: tuple[Candidate, Region]) -> float:
        key = (id(a[0]), id(b[0]))
        if key not in leg_cache:
            v = reach(fields[key[0]], b[1]) if key[0] in fields else reach(fields[key[1]], a[1])
            leg_cache[key] = leg_cache[(key[1], key[0])] = v
        return leg_cache[key]

    first = {id(c): reach(from_start, n) for r in ranked for c, n in r}
    out = []
    for combo in itertools.product(*ranked):
        best_len, best_perm = np.inf, None
        for perm in itertools.permutations(combo):
            length = first[id(perm[0][0])] + sum(
                leg(a, b) for a, b in zip(perm[:-1], perm[1:], strict=True)
            )
            if length < best_len:
                best_len, best_perm = length, perm
        if best_perm is None or not np.isfinite(best_len):
            continue
        legs = [first[id(best_perm[0][0])]] + [
            leg(a, b) for a, b in zip(best_perm[:-1], best_perm[1:], strict=True)
        ]
        path = [c for c, _ in best_perm]
        if cfg.discount_legs:  # eq. 3.3 as written: later legs count less
            score = sum(
                cfg.alpha0 ** (-j) * (cfg.value(c.mu, c.sigma) - cfg.alpha2 * d / travel.cell_m)
                for j, (c, d) in enumerate(zip(path, legs, strict=True))
            )
        else:  # the route is walked whatever the map's confidence: its length in full
            score = (
                sum(cfg.alpha0 ** (-j) * cfg.value(c.mu, c.sigma) for j, c in enumerate(path))
                - cfg.alpha2 * best_len / travel.cell_m
            )
        out.append((float(score), float(best_len), path))
    return out


def choose(
    scored: list[tuple[float, float, list[Candidate]]],
    current: list[Candidate] | None,
    margin: float,
) -> list[Candidate]:
    """The best of ``scored`` paths (highest score; equal scores: the shorter route) — unless a
    path that goes on to the instance being approached (``current[0]``) is within ``margin`` of
    it: then the best such path (hysteresis)."""
    if not scored:
        return []

    def key(p):
        return (-round(p[0], 9), p[1])

    best = min(scored, key=key)
    if current:
        kept = [p for p in scored if _same_instance(current[0], p[2][0])]
        if kept:
            k = min(kept, key=key)
            if best[0] < k[0] + margin:
                return k[2]
    return best[2]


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
            cfg.value(c.mu, c.sigma) - cfg.alpha2 * np.linalg.norm(here - prev)
        )
        prev = here
    return float(total)


def _per_class(mu, sigma, targets, cfg, k, exclude=()):
    """Per target class its candidates (the first ``k``; None: all), without the instances of
    ``exclude`` (ones the agent reached and found not to be targets)."""
    floor = cfg.min_score if cfg.legs == "euclidean" else max(cfg.min_score, cfg.explore_below)
    out = [
        [
            cand
            for cand in instances(
                cfg.value(mu[c], sigma[c]), mu[c], sigma[c], c, floor, cfg.relative_score
            )
            if not any(_same_instance(x, cand) for x in exclude)
        ][:k]
        for c in targets
    ]
    return [cands for cands in out if cands]


def select_path(
    start: tuple[int, int],
    mu: np.ndarray,
    sigma: np.ndarray,
    targets: list[int],
    cfg: GoalConfig,
    travel: TravelMap | None = None,
    current: list[Candidate] | None = None,
    exclude: list[Candidate] = (),
) -> list[Candidate]:
    """The best path through one candidate per remaining target class (eq. 3.3). Geodesic legs
    (``cfg.legs``, needs ``travel``; see the module docstring): every instance is a candidate
    before :func:`geodesic_paths` keeps the k best reachable ones per class; ``current`` (the
    path being followed) is kept unless a new one beats it by ``cfg.switch_margin``. Euclidean
    legs (the thesis): top-k instances per class by score, every combination ordered by its
    shortest straight-line tour. Empty when no class has a (reachable) candidate."""
    cfg.validate()
    if cfg.legs == "geodesic" and travel is not None:
        per_class = _per_class(mu, sigma, targets, cfg, None, exclude)
        return choose(geodesic_paths(start, per_class, travel, cfg), current, cfg.switch_margin)
    best, best_score = [], -np.inf
    for combo in itertools.product(*_per_class(mu, sigma, targets, cfg, cfg.k)):
        path = visiting_order(np.asarray(start), list(combo))
        s = path_score(np.asarray(start), path, cfg)
        if s > best_score:
            best, best_score = path, s
    return best


def select_greedy(
    start: tuple[int, int],
    mu: np.ndarray,
    sigma: np.ndarray,
    targets: list[int],
    cfg: GoalConfig,
    travel: TravelMap | None = None,
    current: list[Candidate] | None = None,
    exclude: list[Candidate] = (),
) -> list[Candidate]:
    """Baseline: L2M's single-object policy applied to the targets one by one — the candidate
    with the best μ + α1σ − α2·d over all remaining classes, alone (no look-ahead); d geodesic
    or straight as ``cfg.legs`` says."""
    cfg.validate()
    if cfg.legs == "geodesic" and travel is not None:
        scored = [
            p
            for cands in _per_class(mu, sigma, targets, cfg, None, exclude)
            for p in geodesic_paths(start, [cands], travel, cfg)
        ]
        return choose(scored, current, cfg.switch_margin)
    best, best_score = [], -np.inf
    for cands in _per_class(mu, sigma, targets, cfg, cfg.k):
        for cand in cands:
            s = cfg.value(cand.mu, cand.sigma) - cfg.alpha2 * float(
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
    reachable: np.ndarray | None = None,
) -> tuple[int, int] | None:
    """Baseline without prediction: the nearest frontier cell at least ``min_distance_cells``
    away (closer ones are explored by getting there); with ``yaw`` (rad, 0 = +col, π/2 = +row)
    turning to face it costs up to ``turn_cost_cells`` more, so the agent keeps going rather
    than swinging round to a frontier just behind it; with ``reachable`` (bool (H, W)) only
    frontier cells the agent can get to. None when the map has no (reachable) frontier."""
    cells = frontier_cells(free, unknown)
    if reachable is not None:
        cells = cells[reachable[cells[:, 0], cells[:, 1]]]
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
