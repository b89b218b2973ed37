"""Convex parts and furniture models: the geometry every scene object is made of.

A :class:`FurnitureModel` is a visual mesh per material plus convex collision parts, in the object
frame: x along the width, y along the depth with the back at ``y = -depth/2`` and the front facing
+y, z up from the floor at ``z = 0``. Parts are MuJoCo primitives where the shape is one (kept
exactly) or convex meshes (CoACD's output, or the hull of a convex shape).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import trimesh

CYLINDER_SECTIONS = 16
_UNIT_BOX = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
_ANGLES = np.linspace(0, 2 * np.pi, CYLINDER_SECTIONS, endpoint=False)
_UNIT_CYLINDER = np.array([[np.cos(a), np.sin(a), z] for z in (-0.5, 0.5) for a in _ANGLES])
_UNIT_SPHERE = np.asarray(trimesh.creation.icosphere(subdivisions=1).vertices)


@dataclass
class Part:
    """One convex collision part, axis-aligned in the object frame.

    kind: ``box`` (size = full extents x, y, z in m), ``cylinder`` (size = radius, height; axis z),
    ``ellipsoid`` (size = semi-axes x, y, z) or ``mesh`` (``vertices`` (V, 3) of a convex hull).
    pos: centre in the object frame, m.
    """

    kind: str
    size: np.ndarray
    pos: np.ndarray
    vertices: np.ndarray | None = None

    def trimesh(self) -> trimesh.Trimesh:
        """The part as a triangle mesh in the object frame."""
        if self.kind == "box":
            mesh = trimesh.creation.box(extents=self.size)
        elif self.kind == "cylinder":
            mesh = trimesh.creation.cylinder(
                radius=self.size[0], height=self.size[1], sections=CYLINDER_SECTIONS
            )
        elif self.kind == "ellipsoid":
            mesh = trimesh.creation.icosphere(subdivisions=1)
            mesh.apply_scale(self.size)
        elif self.kind == "mesh":
            return trimesh.convex.convex_hull(self.vertices)
        else:
            raise ValueError(f"unknown part kind '{self.kind}' (box, cylinder, ellipsoid, mesh)")
        mesh.apply_translation(self.pos)
        return mesh

    def points(self) -> np.ndarray:
        """Vertices (V, 3) of the part in the object frame (for footprints and bounds)."""
        if self.kind == "mesh":
            return np.asarray(self.vertices, dtype=float)
        if self.kind == "box":
            return _UNIT_BOX * self.size + self.pos
        if self.kind == "cylinder":
            return _UNIT_CYLINDER * np.array([self.size[0], self.size[0], self.size[1]]) + self.pos
        return _UNIT_SPHERE * self.size + self.pos

    def scaled(self, scale: np.ndarray) -> Part:
        """This part under the axis-aligned scale ``scale`` (3,): convex stays convex."""
        scale = np.asarray(scale, dtype=float)
        if self.kind == "mesh":
            return Part("mesh", self.size, self.pos * scale, self.vertices * scale)
        if self.kind == "cylinder" and not np.isclose(scale[0], scale[1]):
            # An anisotropic cylinder is no longer a cylinder: keep it exact as a mesh.
            return Part("mesh", self.size, self.pos * scale, self.points() * scale)
        size = self.size * (scale[[0, 2]] if self.kind == "cylinder" else scale)
        return Part(self.kind, size, self.pos * scale)


def box(cx: float, cy: float, z0: float, sx: float, sy: float, sz: float) -> Part:
    """A box part of extents (sx, sy, sz) m, centred at (cx, cy) with its bottom at z0."""
    return Part("box", np.array([sx, sy, sz], float), np.array([cx, cy, z0 + sz / 2], float))


def cylinder(cx: float, cy: float, z0: float, radius: float, height: float) -> Part:
    """A vertical cylinder part with its bottom at z0."""
    return Part("cylinder", np.array([radius, height], float), np.array([cx, cy, z0 + height / 2]))


def ellipsoid(cx: float, cy: float, cz: float, rx: float, ry: float, rz: float) -> Part:
    """An ellipsoid part centred at (cx, cy, cz) with semi-axes (rx, ry, rz)."""
    return Part("ellipsoid", np.array([rx, ry, rz], float), np.array([cx, cy, cz], float))


@dataclass
class FurnitureModel:
    """One piece of furniture, ready to place: visuals by material, convex collision parts.

    visuals: material name → triangle mesh (object frame). parts: convex collision parts.
    template: the template it came from (``"bathtub/basin"``); decomposed: whether CoACD made
    its parts.
    """

    category: str
    template: str
    visuals: dict[str, trimesh.Trimesh]
    parts: list[Part]
    decomposed: bool = False
    info: dict = field(default_factory=dict)

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds of the collision parts in the object frame, m."""
        pts = np.concatenate([p.points() for p in self.parts])
        return np.stack([pts.min(0), pts.max(0)])

    @property
    def extents(self) -> np.ndarray:
        """(3,) width, depth, height, m."""
        b = self.bounds
        return b[1] - b[0]


def visuals_from_parts(
    parts_by_material: dict[str, list[Part]],
) -> dict[str, trimesh.Trimesh]:
    """Merge the parts of each material into one visual mesh (fewer geoms render faster)."""
    return {
        material: trimesh.util.concatenate([p.trimesh() for p in parts])
        for material, parts in parts_by_material.items()
        if parts
    }


def model_from_parts(
    category: str, template: str, parts_by_material: dict[str, list[Part]], **info
) -> FurnitureModel:
    """A model whose convex primitives are both its collision parts (exactly) and its visuals."""
    parts = [p for ps in parts_by_material.values() for p in ps]
    return FurnitureModel(
        category, template, visuals_from_parts(parts_by_material), parts, info=info
    )


def yaw_matrix(yaw: float) -> np.ndarray:
    """(3, 3) rotation about z by ``yaw`` radians."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
