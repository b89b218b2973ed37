"""Scene objects: a furniture model (or structure) posed in the world."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from mjnav.scene.columns import column_intervals, hull_equations
from mjnav.scene.parts import FurnitureModel, yaw_matrix


@dataclass(eq=False)
class SceneObject:
    """One object of a scene: ``model`` at world position ``pos`` (3,) m with heading ``yaw`` rad.

    id: unique within the scene (≥ 1); the instance id of segmentation renders.
    room_id: the room it stands in (None for structure spanning rooms).
    support_id: the object it rests on (a cushion on a sofa), if any.
    """

    id: int
    category: str
    model: FurnitureModel
    pos: np.ndarray
    yaw: float = 0.0
    room_id: int | None = None
    support_id: int | None = None
    info: dict = field(default_factory=dict)

    @property
    def rotation(self) -> np.ndarray:
        return yaw_matrix(self.yaw)

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Object-frame points (N, 3) → world frame."""
        return points @ self.rotation.T + self.pos

    @cached_property
    def world_hulls(self) -> list[np.ndarray]:
        """Vertices (V, 3) of each convex collision part in the world frame."""
        return [self.to_world(p.points()) for p in self.model.parts]

    @cached_property
    def hull_equations(self) -> list[np.ndarray]:
        return [hull_equations(h) for h in self.world_hulls]

    @cached_property
    def aabb(self) -> np.ndarray:
        """(2, 3) world-frame bounds of the collision parts."""
        pts = np.concatenate(self.world_hulls)
        return np.stack([pts.min(0), pts.max(0)])

    def top_at(self, xy: np.ndarray, below_m: float = np.inf) -> np.ndarray:
        """(P,) height of the highest surface of this object under z = ``below_m`` at each (x, y);
        -inf where the object is not there."""
        out = np.full(len(xy), -np.inf)
        for eq in self.hull_equations:
            bottom, top = column_intervals(eq, xy)
            hit = bottom <= np.minimum(top, below_m)
            out = np.where(hit, np.maximum(out, np.minimum(top, below_m)), out)
        return out

    def manifest_entry(self) -> dict:
        lo, hi = self.aabb
        return {
            "id": self.id,
            "category": self.category,
            "template": self.model.template,
            "room_id": self.room_id,
            "support_id": self.support_id,
            "position": [round(float(v), 4) for v in self.pos],
            "yaw": round(float(self.yaw), 6),
            "bbox_min": [round(float(v), 4) for v in lo],
            "bbox_max": [round(float(v), 4) for v in hi],
            "decomposed": self.model.decomposed,
            "num_parts": len(self.model.parts),
            **({"info": self.info} if self.info else {}),
        }


def aabb_overlap(a: np.ndarray, b: np.ndarray, margin: float = 0.0) -> bool:
    """Whether two (2, 3) boxes overlap by more than ``margin`` on every axis."""
    return bool(np.all(np.minimum(a[1], b[1]) - np.maximum(a[0], b[0]) > margin))
