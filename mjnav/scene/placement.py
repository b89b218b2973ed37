"""Placing furniture in a room: against walls, in corners, around tables, on surfaces, on walls.

A :class:`RoomFurnisher` accepts an object only if it stays inside the room, overlaps nothing
(3-D boxes, so a picture may hang above a sofa), keeps door approaches clear, and leaves the room
navigable: after each floor object the free space for an agent of ``body.radius_m`` must
still join every door in one component, and every object must have a reachable cell within
``body.success_distance_m`` of it. The recipes that say what goes where are in
:mod:`mjnav.scene.recipes`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from mjnav.geometry import Body
from mjnav.scene.furniture import FurnitureLibrary
from mjnav.scene.grids import GridSpec, obstacle_mask, view_points
from mjnav.scene.layout import Door, Room
from mjnav.scene.objects import SceneObject, aabb_overlap
from mjnav.scene.parts import FurnitureModel, yaw_matrix

SIDES = ("south", "north", "west", "east")
# Heading that turns an object's front (+y) away from each wall, into the room.
SIDE_YAW = {"south": 0.0, "north": np.pi, "west": -np.pi / 2, "east": np.pi / 2}
OPPOSITE = {"south": "north", "north": "south", "west": "east", "east": "west"}
# For corner pieces built with walls at local -y and -x: which end of the wall (t) that is.
CORNER_T = {"south": 0.0, "north": 1.0, "west": 1.0, "east": 0.0}
WALL_GAP_M = 0.01
GRID_CELL_M = 0.05


@dataclass
class PlacementRules:
    body: Body = field(default_factory=Body)  # the agent the free space is kept for
    door_clearance_m: float = 1.0  # keep-out depth in front of each door
    min_main_component: float = 0.7  # share of the room's free cells that must be joined
    attempts: int = 12


def rotated_bounds(model: FurnitureModel, yaw: float) -> np.ndarray:
    """(2, 3) bounds of ``model`` turned by ``yaw`` (a multiple of 90°) about its origin."""
    lo, hi = model.bounds
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    pts = corners @ yaw_matrix(yaw).T
    return np.stack([pts.min(0), pts.max(0)])


class RoomFurnisher:
    """Places objects in one room, rejecting any that break the rules above."""

    def __init__(
        self,
        room: Room,
        wall_thickness_m: float,
        doors: list[Door],
        library: FurnitureLibrary,
        rng: np.random.Generator,
        first_id: int,
        rules: PlacementRules | None = None,
    ):
        self.room, self.library, self.rng, self.rules = (
            room,
            library,
            rng,
            rules or PlacementRules(),
        )
        self.interior = np.array(room.interior(wall_thickness_m))
        self.doors = [d for d in doors if room.id in d.rooms]
        self.keepouts = [self._door_keepout(d) for d in self.doors]
        self.objects: list[SceneObject] = []
        self.next_id = first_id
        self._origin = self.interior[:2]
        size = self.interior[2:] - self.interior[:2]
        self._shape = (int(np.ceil(size[1] / GRID_CELL_M)), int(np.ceil(size[0] / GRID_CELL_M)))
        self._blocked = np.zeros(self._shape, dtype=bool)
        self._spec = GridSpec(self._origin, GRID_CELL_M, self._shape)

    # -- geometry of the room --------------------------------------------------------------------
    def _door_keepout(self, door: Door) -> np.ndarray:
        x0, y0, x1, y1 = self.interior
        half = door.width_m / 2 + 0.15
        depth = self.rules.door_clearance_m
        if door.axis == "x":  # wall along x at y = line: into the room is +y or -y
            inward = 1 if abs(door.line - self.room.rect[1]) < 1e-4 else -1
            ya, yb = (y0, y0 + depth) if inward > 0 else (y1 - depth, y1)
            return np.array([door.centre - half, ya, door.centre + half, yb])
        inward = 1 if abs(door.line - self.room.rect[0]) < 1e-4 else -1
        xa, xb = (x0, x0 + depth) if inward > 0 else (x1 - depth, x1)
        return np.array([xa, door.centre - half, xb, door.centre + half])

    def door_cells(self) -> list[tuple[int, int]]:
        """Grid cells just inside each door, which must stay reachable."""
        cells = []
        for k in self.keepouts:
            centre = (k[:2] + k[2:]) / 2
            rc = ((centre - self._origin) / GRID_CELL_M).astype(int)
            cells.append((min(rc[1], self._shape[0] - 1), min(rc[0], self._shape[1] - 1)))
        return cells

    def wall_pose(
        self, model: FurnitureModel, side: str, t: float, z: float = 0.0
    ) -> tuple[np.ndarray, float]:
        """Pose that puts ``model``'s back against wall ``side`` at fraction ``t`` along it."""
        yaw = SIDE_YAW[side]
        lo, hi = rotated_bounds(model, yaw)
        x0, y0, x1, y1 = self.interior
        g = WALL_GAP_M
        if side in ("south", "north"):
            x = (x0 + g - lo[0]) + t * max((x1 - x0 - 2 * g) - (hi[0] - lo[0]), 0.0)
            y = y0 + g - lo[1] if side == "south" else y1 - g - hi[1]
        else:
            y = (y0 + g - lo[1]) + t * max((y1 - y0 - 2 * g) - (hi[1] - lo[1]), 0.0)
            x = x0 + g - lo[0] if side == "west" else x1 - g - hi[0]
        return np.array([x, y, z - lo[2]]), yaw

    # -- acceptance --------------------------------------------------------------------------------
    def _fits(self, obj: SceneObject, ignore: set[int]) -> bool:
        lo, hi = obj.aabb
        x0, y0, x1, y1 = self.interior
        tol = 1e-3
        if lo[0] < x0 - tol or lo[1] < y0 - tol or hi[0] > x1 + tol or hi[1] > y1 + tol:
            return False
        if any(aabb_overlap(obj.aabb, o.aabb) for o in self.objects if o.id not in ignore):
            return False
        return not any(
            np.all(np.minimum(hi[:2], k[2:]) > np.maximum(lo[:2], k[:2])) for k in self.keepouts
        )

    def _navigable(self, blocked: np.ndarray, objects: list[SceneObject]) -> bool:
        r = self.rules.body.radius_m / GRID_CELL_M
        padded = np.pad(~blocked, 1, constant_values=False)  # walls all round
        free = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] > r
        labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=int))
        doors = {labels[c] for c in self.door_cells()}
        if 0 in doors or len(doors) > 1:
            return False
        main = labels == (doors.pop() if doors else np.bincount(labels.ravel())[1:].argmax() + 1)
        if main.sum() < self.rules.min_main_component * free.sum():
            return False
        # The bundle's view points (same definition, house grid), with a margin for the grids'
        # different alignment.
        reach = self.rules.body.success_distance_m - 2 * GRID_CELL_M
        return all(len(view_points(o, main, self._spec, reach)) for o in objects)

    def try_add(self, obj: SceneObject, ignore: set[int] = frozenset()) -> bool:
        """Add ``obj`` if it obeys every rule; returns whether it was added."""
        if not self._fits(obj, set(ignore)):
            return False
        footprint = obstacle_mask([obj], self._spec, self.rules.body.height_m)
        blocked = self._blocked | footprint
        if footprint.any() and not self._navigable(blocked, self.objects + [obj]):
            return False
        self._blocked = blocked
        self.objects.append(obj)
        self.next_id += 1
        return True

    def make(
        self, model: FurnitureModel, pos: np.ndarray, yaw: float, support: SceneObject | None = None
    ) -> SceneObject:
        return SceneObject(
            self.next_id,
            model.category,
            model,
            np.asarray(pos, float),
            float(yaw),
            self.room.id,
            support.id if support is not None else None,
        )

    # -- placement strategies ----------------------------------------------------------------------
    def against_wall(
        self,
        template: str | list[str],
        sides: tuple[str, ...] = SIDES,
        z: float = 0.0,
        t: float | None = None,
        corner: bool = False,
        attempts: int | None = None,
    ) -> SceneObject | None:
        """A new variant with its back to one of ``sides`` (random position); with a list of
        templates, each is tried in turn until one fits."""
        for name in [template] if isinstance(template, str) else template:
            model = self.library.sample(name, self.rng)
            for _ in range(attempts or self.rules.attempts):
                side = sides[int(self.rng.integers(len(sides)))]
                tt = CORNER_T[side] if corner else (self.rng.random() if t is None else t)
                pos, yaw = self.wall_pose(model, side, tt, z)
                obj = self.make(model, pos, yaw)
                if self.try_add(obj):
                    obj.info["wall"] = side
                    return obj
        return None

    def free_standing(
        self,
        template: str | list[str],
        margins_m: tuple[float, ...] = (0.8, 0.6),
        attempts: int | None = None,
    ) -> SceneObject | None:
        """A new variant away from the walls, axis-aligned; templates and wall margins are
        tried in turn (the first that fits wins)."""
        x0, y0, x1, y1 = self.interior
        for name in [template] if isinstance(template, str) else template:
            model = self.library.sample(name, self.rng)
            for margin in margins_m:
                for _ in range(attempts or self.rules.attempts):
                    yaw = float(self.rng.integers(4)) * np.pi / 2
                    lo, hi = rotated_bounds(model, yaw)
                    ax, bx = x0 + margin - lo[0], x1 - margin - hi[0]
                    ay, by = y0 + margin - lo[1], y1 - margin - hi[1]
                    if ax > bx or ay > by:
                        continue
                    pos = np.array([self.rng.uniform(ax, bx), self.rng.uniform(ay, by), -lo[2]])
                    obj = self.make(model, pos, yaw)
                    if self.try_add(obj):
                        return obj
        return None

    def relative(
        self,
        anchor: SceneObject,
        template: str,
        local_xy: tuple[float, float],
        dyaw: float = 0.0,
        on_top: bool = False,
        model: FurnitureModel | None = None,
    ) -> SceneObject | None:
        """A variant placed at ``local_xy`` in ``anchor``'s frame (its origin at the model's
        footprint centre), turned by ``dyaw``; with ``on_top``, resting on ``anchor``'s surface."""
        model = model or self.library.sample(template, self.rng)
        yaw = anchor.yaw + dyaw
        lo, hi = rotated_bounds(model, yaw)
        centre_world = anchor.to_world(np.array([local_xy[0], local_xy[1], 0.0]))
        pos = np.array(
            [centre_world[0] - (lo[0] + hi[0]) / 2, centre_world[1] - (lo[1] + hi[1]) / 2, -lo[2]]
        )
        support = None
        if on_top:
            probe = (
                pos[:2]
                + np.array([[lo[0], lo[1]], [hi[0], lo[1]], [lo[0], hi[1]], [hi[0], hi[1]]]) * 0.9
            )
            probe = np.vstack([probe, pos[:2] + (lo[:2] + hi[:2]) / 2])
            tops = anchor.top_at(probe)
            if not np.all(np.isfinite(tops)) or np.ptp(tops) > 0.03:
                return None
            pos[2] = tops.max() + 0.002 - lo[2]
            support = anchor
        obj = self.make(model, pos, yaw, support)
        return obj if self.try_add(obj, ignore={anchor.id} if on_top else set()) else None

    def seat_line(self, anchor: SceneObject, fraction: float = 0.6) -> float | None:
        """Local y, from the back, where ``anchor``'s top first drops below ``fraction`` of its
        height: the front of a sofa's back or a bed's headboard."""
        lo, hi = anchor.model.bounds
        for y in np.linspace(lo[1], hi[1], 40):
            world = anchor.to_world(np.array([[0.0, y, 0.0]]))[:, :2]
            if anchor.top_at(world)[0] < fraction * hi[2]:
                return float(y)
        return None
