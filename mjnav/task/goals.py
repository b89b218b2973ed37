"""Targets of a scene: each instance's view points, its geodesic field, and shortest routes.

The one definition (DESIGN.md, Targets): a category is reached when the agent stands on a view
point of one of its instances — a navigable cell within the success distance of the object's
footprint (stored in the bundle). An episode's shortest route ``d`` is the shortest walk from
the start that stands on a view point of each category in turn, in any order, each leg starting
where the previous one arrived (``mjnav.task.routes``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjnav.errors import ConfigError
from mjnav.scene.grids import main_component
from mjnav.scene.loader import SceneBundle
from mjnav.task.geodesic import geodesic_field
from mjnav.task.routes import Route, RouteGraph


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
    _masks: dict[str, np.ndarray] = field(default_factory=dict)
    _graph: RouteGraph | None = None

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
        if category not in self.instances:
            return False
        if category not in self._masks:  # built once: the oracle stop asks on every step
            mask = np.zeros(self.main_component.size, dtype=bool)
            mask[self.view_points(category)] = True
            self._masks[category] = mask
        return bool(self._masks[category][cell_index])

    @property
    def graph(self) -> RouteGraph:
        """The route graph of the main navigable region (built once)."""
        if self._graph is None:
            self._graph = RouteGraph(self.main_component, self.bundle.nav_spec.cell_m)
        return self._graph

    def view_points(self, category: str) -> np.ndarray:
        """Flat cells where ``category`` counts as reached (all its instances' view points)."""
        return np.unique(np.concatenate([i.cells for i in self.instances[category]]))

    def route(self, start_cell: int, categories: list[str], with_path: bool = False) -> Route:
        """The exact shortest route from the flat cell ``start_cell`` through a view point of
        each category, in any order (``Route.length_m`` inf when one cannot be reached)."""
        missing = [c for c in categories if c not in self.instances]
        if missing:
            raise ConfigError(
                f"scene {self.bundle.path.name} has no reachable {', '.join(missing)}; it has {sorted(self.instances)}"
            )
        return self.graph.shortest_route(
            start_cell, {c: self.view_points(c) for c in categories}, with_path
        )

    def instance_at(self, category: str, cell_index: int) -> int:
        """Object id of the first instance of ``category`` with the flat cell as a view point."""
        for inst in self.instances[category]:
            if cell_index in inst.cells:
                return inst.object_id
        raise ConfigError(f"cell {cell_index} is no view point of {category}")

    def shortest_route(
        self, start_cell: int, categories: list[str]
    ) -> tuple[float, list[str], list[int]]:
        """(length m, order of categories, instance ids) of the shortest route from the flat
        cell ``start_cell`` through one instance of each category, in any order."""
        r = self.route(start_cell, categories)
        instances = [self.instance_at(c, x) for c, x in zip(r.order, r.reach_cells, strict=True)]
        return r.length_m, r.order, instances


def _cells_of(bundle: SceneBundle, object_id: int) -> np.ndarray:
    ids = bundle.view_point_object_ids
    k = np.searchsorted(ids, object_id)
    if k >= len(ids) or ids[k] != object_id:
        return np.zeros(0, dtype=np.int64)
    return bundle.view_point_cells[
        bundle.view_point_offsets[k] : bundle.view_point_offsets[k + 1]
    ].astype(np.int64)
