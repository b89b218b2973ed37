"""Exact shortest routes through one view point of each of N categories, in any order.

The route of an episode starts at the agent's cell, walks to a view point of one category, from
*that cell* on to a view point of the next, and so on: its length is

    d = min over orders (c1 … cN) and cells x_k ∈ V(c_k) of geo(start, x1) + geo(x1, x2) + …

(DESIGN.md, Targets; thesis 4.2.2). Measuring each leg set to set, from whichever cell of the
previous set lies nearest the next one, gives only a lower bound of this: the agent cannot jump
between the cells of a set.

Distances are shortest paths on a graph over the navigable cells with 16 neighbours (the 8
king moves and the 8 knight moves, a knight move only where both cells it passes over are
navigable too): exact on that graph, within 2.7 % of the straight line in any direction (1 %
on average over directions) and never shorter than it. The minimum is a dynamic programme over
subsets of categories: the cost of having visited the set S and standing on a cell of V(last)
is propagated to every cell by one multi-source Dijkstra seeded with those costs, then read on
the view points of each category not yet in S. The last leg needs no propagation: the graph is
undirected, so each category's own field (kept per graph) gives the rest of the way from any
cell. For N categories that is 1 + Σ_{k<N-1} C(N, k)·k Dijkstra runs per route (1 for N = 2,
4 for N = 3) plus one field per category and scene, each a few milliseconds on a house's grid.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mjnav.errors import ConfigError

# (d_row, d_col) of the moves kept once per undirected edge; the reverse moves are implied
_KING = ((0, 1), (1, 0), (1, 1), (1, -1))
_KNIGHT = ((1, 2), (2, 1), (2, -1), (1, -2))


@dataclass
class Route:
    """A shortest route: its length (m), the categories in the order reached, the navigation
    cell (flat index) where each is reached, and every cell it passes (start first)."""

    length_m: float
    order: list[str] = field(default_factory=list)
    reach_cells: list[int] = field(default_factory=list)
    path_cells: list[int] = field(default_factory=list)


class RouteGraph:
    """The 16-neighbour graph of a navigation grid's navigable cells, with exact shortest routes
    through view-point sets."""

    def __init__(self, navigable: np.ndarray, cell_m: float):
        """``navigable``: (R, C) bool; ``cell_m``: cell size (m)."""
        self.shape = navigable.shape
        self.cell_m = float(cell_m)
        self.cells = np.flatnonzero(navigable)  # node k is the flat cell cells[k]
        self.node_of = np.full(navigable.size, -1, dtype=np.int64)
        self.node_of[self.cells] = np.arange(len(self.cells))
        self._fields: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        src, dst, length = _edges(navigable, self.cell_m, self.node_of)
        n = len(self.cells)
        # directed both ways, plus one extra node n (the seeds' source) with no edges in
        order = np.argsort(np.r_[src, dst], kind="stable")
        self._indices = np.r_[dst, src][order].astype(np.int32)
        self._data = np.r_[length, length][order]
        counts = np.bincount(np.r_[src, dst], minlength=n)
        self._indptr = np.r_[0, np.cumsum(counts), len(self._data)].astype(np.int32)

    @property
    def num_nodes(self) -> int:
        return len(self.cells)

    def nodes(self, flat_cells: np.ndarray) -> np.ndarray:
        """Node indices of flat cells; cells that are not navigable are dropped."""
        k = self.node_of[np.asarray(flat_cells, dtype=np.int64)]
        return k[k >= 0]

    def distances(
        self, seeds: np.ndarray, seed_costs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Shortest path length (m) from the seeds to every node, a seed costing its
        ``seed_costs`` (default 0) before the walk starts; inf where unreachable. Returns
        (distance (n,), predecessor (n,)): a seed's predecessor is -1 (the path starts there)."""
        n = self.num_nodes
        seeds = np.asarray(seeds, dtype=np.int64)
        costs = np.zeros(len(seeds)) if seed_costs is None else np.asarray(seed_costs, float)
        keep = np.isfinite(costs)
        seeds, costs = seeds[keep], costs[keep]
        if len(seeds) == 0:
            return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
        # a seed with cost 0 would be dropped by scipy as an explicit zero: shift every seed by
        # one constant and take it off again
        shift = 1.0
        graph = csr_matrix(
            (
                np.r_[self._data, costs + shift],
                np.r_[self._indices, seeds.astype(np.int32)],
                np.r_[self._indptr[:-1], len(self._data) + len(seeds)].astype(np.int32),
            ),
            shape=(n + 1, n + 1),
        )
        dist, pred = dijkstra(graph, directed=True, indices=n, return_predecessors=True)
        pred = pred[:n].astype(np.int64)
        pred[(pred == n) | (pred < 0)] = -1  # from the seeds' source, or unreachable
        return dist[:n] - shift, pred

    def trace(self, pred: np.ndarray, node: int) -> list[int]:
        """Nodes from the seed of ``node``'s shortest path to ``node``."""
        out = [int(node)]
        while pred[out[-1]] >= 0:
            out.append(int(pred[out[-1]]))
        return out[::-1]

    def field(self, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``distances(seeds)`` from a fixed set (a category's view points), kept for reuse."""
        key = np.asarray(seeds, dtype=np.int64).tobytes()
        if key not in self._fields:
            self._fields[key] = self.distances(seeds)
        return self._fields[key]

    def shortest_route(
        self, start_cell: int, view_points: dict[str, np.ndarray], with_path: bool = False
    ) -> Route:
        """The exact shortest route from the flat cell ``start_cell`` through one cell of each
        category's view points (``view_points``: category → flat cells), in any order.
        Length inf (and no order) when some category cannot be reached."""
        start = self.nodes(np.array([start_cell]))
        if len(start) == 0:
            raise ConfigError(
                f"route start cell {start_cell} is not navigable; starts must lie on the navigation grid's free cells"
            )
        cats = list(view_points)
        if not cats:
            return Route(0.0, [], [], [int(start_cell)])
        sets = {c: np.unique(self.nodes(view_points[c])) for c in cats}
        if len(cats) == 1:  # one leg: the category's own field, read at the start
            route = Route(0.0, [], [], [int(start_cell)] if with_path else [])
            return self._last_leg(route, int(start[0]), cats[0], sets, with_path)
        d0, p0 = self.distances(start)
        # a state (visited categories as a sorted tuple, the last one) holds the cost of every
        # cell of V(last) and, per cell, which earlier state its best cost came through
        cost = {((c,), c): d0[sets[c]] for c in cats}
        parent = {s: ([None], np.zeros(len(v), dtype=np.int64)) for s, v in cost.items()}
        runs = {None: p0}  # the predecessors of the Dijkstra run that propagated each state
        for size in range(1, len(cats) - 1):
            for state in [s for s in cost if len(s[0]) == size]:
                if np.isfinite(cost[state]).any():
                    self._propagate(state, cats, sets, cost, parent, runs)
        # the last leg needs no propagation: each remaining category's own field (the graph is
        # undirected) gives the rest of the way from every cell of V(last)
        best = (np.inf, None, -1, "", 0.0)
        for state, values in cost.items():
            if len(state[0]) != len(cats) - 1 or not len(values):
                continue
            (last,) = set(cats) - set(state[0])
            total = values + self.field(sets[last])[0][sets[state[1]]]
            k = int(np.argmin(total))
            if total[k] < best[0]:
                best = (float(total[k]), state, k, last, float(values[k]))
        total, state, k, last, before = best
        if state is None or not np.isfinite(total):
            return Route(float("inf"))
        route = self._unwind(before, state, k, sets, parent, runs, with_path)
        return self._last_leg(route, int(sets[state[1]][k]), last, sets, with_path)

    def _propagate(self, state, cats, sets, cost, parent, runs) -> None:
        """Spread ``state``'s costs to every cell and offer them to the states one category on."""
        dist, runs[state] = self.distances(sets[state[1]], cost[state])
        for c in (c for c in cats if c not in state[0]):
            nxt, here = (tuple(sorted((*state[0], c))), c), dist[sets[c]]
            if nxt not in cost:
                cost[nxt], parent[nxt] = here, ([state], np.zeros(len(here), np.int64))
                continue
            better = here < cost[nxt]
            if better.any():
                states, which = parent[nxt]
                states.append(state)
                which[better] = len(states) - 1
                cost[nxt] = np.where(better, here, cost[nxt])

    def _last_leg(self, route: Route, node: int, category: str, sets, with_path: bool) -> Route:
        """``route`` (ending on ``node``) continued to the nearest view point of ``category``."""
        dist, pred = self.field(sets[category])
        if not np.isfinite(dist[node]):
            return Route(float("inf"))
        leg = self.trace(pred, node)[::-1]  # node → a view point of ``category``
        route.length_m += float(dist[node])
        route.order.append(category)
        route.reach_cells.append(int(self.cells[leg[-1]]))
        if with_path:
            route.path_cells += [int(self.cells[n]) for n in leg[1:]]
        return route

    def _unwind(self, length, state, k, sets, parent, runs, with_path) -> Route:
        """Walk the best route back from its last cell (element ``k`` of V(state's last))."""
        order, reach, path = [], [], []
        node = int(sets[state[1]][k])
        while True:
            order.append(state[1])
            reach.append(int(self.cells[node]))
            states, which = parent[state]
            prev = states[which[k]]
            leg = self.trace(runs[prev], node)  # from the cell the leg started on to ``node``
            path = (leg if prev is None else leg[1:]) + path
            if prev is None:
                break
            k = int(np.searchsorted(sets[prev[1]], leg[0]))
            node, state = leg[0], prev
        cells = [int(self.cells[n]) for n in path] if with_path else []
        return Route(length, order[::-1], reach[::-1], cells)


def _edges(
    navigable: np.ndarray, cell_m: float, node_of: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(source node, target node, length m) of every undirected edge, once."""
    rows, cols = navigable.shape
    r, c = np.nonzero(navigable)
    src, dst, length = [], [], []

    def free(rr: np.ndarray, cc: np.ndarray) -> np.ndarray:
        inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        out = np.zeros(len(rr), dtype=bool)
        out[inside] = navigable[rr[inside], cc[inside]]
        return out

    for dr, dc in itertools.chain(_KING, _KNIGHT):
        ok = free(r + dr, c + dc)
        if abs(dr) + abs(dc) == 3:  # a knight move passes over two more cells
            sr, sc = np.sign(dr), np.sign(dc)
            if abs(dc) == 2:
                ok &= free(r, c + sc) & free(r + dr, c + sc)
            else:
                ok &= free(r + sr, c) & free(r + sr, c + dc)
        src.append(node_of[r[ok] * cols + c[ok]])
        dst.append(node_of[(r[ok] + dr) * cols + c[ok] + dc])
        length.append(np.full(ok.sum(), np.hypot(dr, dc) * cell_m))
    return np.concatenate(src), np.concatenate(dst), np.concatenate(length)
