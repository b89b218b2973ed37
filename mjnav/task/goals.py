"""Targets of a scene: each instance's view points, its geodesic field, and shortest routes.

The one definition (DESIGN.md, Targets): a category is reached when the agent stands on a view
point of one of its instances — a navigable cell within the success distance of the object's
footprint (stored in the bundle). An episode's shortest route ``d`` is the minimum, over the
orders of its categories and over their instances, of geo(start, V1) + geo(V1, V2) + …, where
geo(A, B) between view-point sets is the shortest path from any cell of A to B.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from mjnav.scene.grids import main_component
from mjnav.scene.loader import SceneBundle
from mjnav.task.geodesic import geodesic_field


@dataclass
class Instance:
    object_id: int
    category: str
    position: list[float]  # centre of the object's box, m
    cells: np.ndarray  # flat indices of its view points (navigation grid)


@dataclass
class SceneGoals:
    """The target instances of one bundle, with lazily computed geodesic fields."""

    bundle: SceneBundle
    main_component: np.ndarray  # (R, C) bool: navigable cells connected to the largest region
    instances: dict[str, list[Instance]] = field(default_factory=dict)
    _fields: dict[int, np.ndarray] = field(default_factory=dict)

    @classmethod
    def from_bundle(cls, bundle: SceneBundle) -> SceneGoals:
        goals = cls(bundle, main_component(bundle.navigation))
        main = goals.main_component
        for oid, obj in sorted(bundle.objects.items()):
            if obj["category"] in ("structure", "free-space", "void"):
                continue
            cells = _cells_of(bundle, oid)
            cells = cells[main.flat[cells]] if len(cells) else cells
            if len(cells) == 0:
                continue  # never a target: no navigable path reaches it
            centre = ((np.array(obj["bbox_min"]) + np.array(obj["bbox_max"])) / 2).tolist()
            goals.instances.setdefault(obj["category"], []).append(
                Instance(oid, obj["category"], centre, cells)
            )
        return goals

    @property
    def categories(self) -> set[str]:
        return set(self.instances)

    def field(self, inst: Instance) -> np.ndarray:
        """Geodesic distance (m) to the instance's view points, per navigation cell."""
        if inst.object_id not in self._fields:
            nav = self.main_component
            self._fields[inst.object_id] = geodesic_field(
                nav, inst.cells, self.bundle.nav_spec.cell_m
            )
        return self._fields[inst.object_id]

    def category_field(self, category: str) -> np.ndarray:
        """Distance to the nearest view point of any instance of ``category``."""
        return np.min([self.field(i) for i in self.instances[category]], axis=0)

    def reached(self, category: str, cell_index: int) -> bool:
        """Whether the navigation cell ``cell_index`` (flat) is a view point of ``category``."""
        return any(cell_index in set(i.cells.tolist()) for i in self.instances.get(category, ()))

    def shortest_route(
        self, start_cell: int, categories: list[str]
    ) -> tuple[float, list[str], list[int]]:
        """(length m, order of categories, instance ids) of the shortest route from the flat
        cell ``start_cell`` through one instance of each category, in any order."""
        best = (np.inf, [], [])
        legs = self._legs(categories)
        for order in itertools.permutations(categories):
            for choice in itertools.product(*(self.instances[c] for c in order)):
                length = self.field(choice[0]).flat[start_cell]
                for a, b in zip(choice[:-1], choice[1:], strict=True):
                    length += legs[(a.object_id, b.object_id)]
                    if length >= best[0]:
                        break
                if length < best[0]:
                    best = (float(length), list(order), [i.object_id for i in choice])
        return best

    def _legs(self, categories: list[str]) -> dict[tuple[int, int], float]:
        """geo(V_a, V_b) for every pair of instances of different categories."""
        insts = [i for c in categories for i in self.instances[c]]
        return {
            (a.object_id, b.object_id): float(self.field(b).flat[a.cells].min())
            for a in insts
            for b in insts
            if a.category != b.category
        }


def _cells_of(bundle: SceneBundle, object_id: int) -> np.ndarray:
    ids = bundle.view_point_object_ids
    k = np.searchsorted(ids, object_id)
    if k >= len(ids) or ids[k] != object_id:
        return np.zeros(0, dtype=np.int64)
    return bundle.view_point_cells[
        bundle.view_point_offsets[k] : bundle.view_point_offsets[k + 1]
    ].astype(np.int64)
