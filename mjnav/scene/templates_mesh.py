"""Furniture whose shape is not a union of convex primitives: built as one closed mesh at a
reference size, decomposed by CoACD once, and scaled to each variant (an axis-aligned scale keeps
every convex part convex, so variety costs no decompositions).

Each template returns its reference mesh in the object frame (back at -y, floor at z = 0).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh
from shapely.geometry import Point, Polygon

from mjnav.scene.materials import FABRICS


def _box(
    extents: tuple[float, float, float], centre: tuple[float, float, float]
) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(centre)
    return mesh


def _extrude(polygon: Polygon, z0: float, height: float) -> trimesh.Trimesh:
    mesh = trimesh.creation.extrude_polygon(polygon, height)
    mesh.apply_translation([0, 0, z0])
    return mesh


def bathtub_basin() -> trimesh.Trimesh:
    """A built-in bathtub 1.7 × 0.75 × 0.55 m with a rounded basin (box minus a stretched capsule)."""
    outer = _box((1.7, 0.75, 0.55), (0, 0, 0.275))
    basin = trimesh.creation.capsule(height=1.0, radius=0.28, count=[16, 16])
    basin.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    basin.apply_scale([1.0, 1.0, 1.4])
    basin.apply_translation([0, 0, 0.55 + 0.05])
    return outer.difference(basin)


def bathtub_oval() -> trimesh.Trimesh:
    """A freestanding oval tub 1.6 × 0.8 × 0.6 m: an elliptic cylinder hollowed by an ellipsoid."""
    outer = trimesh.creation.cylinder(radius=0.5, height=0.6, sections=32)
    outer.apply_scale([1.6, 0.8, 1.0])
    outer.apply_translation([0, 0, 0.3])
    inner = trimesh.creation.icosphere(subdivisions=3)
    inner.apply_scale([0.72, 0.33, 0.5])
    inner.apply_translation([0, 0, 0.62])
    return outer.difference(inner)


def sink_vanity() -> trimesh.Trimesh:
    """A vanity unit 0.8 × 0.5 × 0.85 m with an oval basin sunk into its top."""
    body = _box((0.8, 0.5, 0.85), (0, 0, 0.425))
    bowl = trimesh.creation.icosphere(subdivisions=3)
    bowl.apply_scale([0.27, 0.17, 0.14])
    bowl.apply_translation([0, 0.03, 0.86])
    return body.difference(bowl)


def sink_pedestal() -> trimesh.Trimesh:
    """A pedestal basin 0.55 × 0.45 × 0.86 m: a bowl on a column, against the wall."""
    basin = _box((0.55, 0.45, 0.18), (0, 0, 0.77))
    bowl = trimesh.creation.icosphere(subdivisions=3)
    bowl.apply_scale([0.2, 0.15, 0.13])
    bowl.apply_translation([0, 0.02, 0.87])
    column = trimesh.creation.cylinder(radius=0.09, height=0.7, sections=20)
    column.apply_translation([0, -0.08, 0.35])
    return basin.difference(bowl).union(column)


def sink_kitchen() -> trimesh.Trimesh:
    """A 0.9 × 0.62 × 0.9 m counter unit with a rectangular basin cut into its top."""
    body = _box((0.9, 0.62, 0.9), (0, 0, 0.45))
    basin = _box((0.6, 0.4, 0.22), (0, 0.02, 0.9 - 0.1))
    return body.difference(basin)


def counter_l_shaped() -> trimesh.Trimesh:
    """An L counter 2.0 × 1.6 × 0.9 m with a curved inner corner, for a room's corner (walls at -y
    and -x)."""
    d = 0.62
    run_x = Polygon([(-1.0, -0.8), (1.0, -0.8), (1.0, -0.8 + d), (-1.0, -0.8 + d)])
    run_y = Polygon([(-1.0, -0.8), (-1.0 + d, -0.8), (-1.0 + d, 0.8), (-1.0, 0.8)])
    corner = Point(-1.0 + d, -0.8 + d).buffer(0.25, quad_segs=6)
    footprint = run_x.union(run_y).union(corner.intersection(_box_poly(-1.0, -0.8, -0.1, 0.1)))
    return _extrude(footprint.simplify(1e-4), 0.0, 0.9)


def _box_poly(x0: float, y0: float, x1: float, y1: float) -> Polygon:
    return Polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


def sofa_curved() -> trimesh.Trimesh:
    """A curved sofa 2.2 × 0.95 × 0.85 m: seat and back follow an arc around a point in front."""
    centre_y, r_front, r_back, r_seat_back = 1.2, 1.2 - 0.0, 2.15, 1.95
    angles = np.linspace(np.deg2rad(240), np.deg2rad(300), 25)

    def band(r0: float, r1: float) -> Polygon:
        outer = [(r1 * np.cos(a), centre_y + r1 * np.sin(a)) for a in angles]
        inner = [(r0 * np.cos(a), centre_y + r0 * np.sin(a)) for a in angles[::-1]]
        return Polygon(outer + inner)

    seat = _extrude(band(r_front, r_seat_back), 0.05, 0.40)
    back = _extrude(band(r_seat_back - 0.01, r_back), 0.05, 0.80)
    base = _extrude(band(r_front + 0.08, r_back - 0.05), 0.0, 0.06)
    mesh = seat.union(back).union(base)
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, 0.0])
    return mesh


@dataclass(frozen=True)
class MeshTemplate:
    """A CoACD template: its reference mesh, the variants' size ranges (m) and materials."""

    name: str
    category: str
    build: Callable[[], trimesh.Trimesh]
    size_lo: tuple[float, float, float]
    size_hi: tuple[float, float, float]
    materials: tuple[str, ...]


MESH_TEMPLATES: tuple[MeshTemplate, ...] = (
    MeshTemplate(
        "bathtub/basin",
        "bathtub",
        bathtub_basin,
        (1.5, 0.7, 0.5),
        (1.8, 0.85, 0.6),
        ("porcelain", "ceramic_white"),
    ),
    MeshTemplate(
        "bathtub/oval",
        "bathtub",
        bathtub_oval,
        (1.45, 0.72, 0.55),
        (1.75, 0.85, 0.65),
        ("porcelain", "ceramic_white"),
    ),
    MeshTemplate(
        "sink/vanity",
        "sink",
        sink_vanity,
        (0.6, 0.45, 0.8),
        (1.0, 0.55, 0.9),
        ("porcelain", "wood_white", "wood_light"),
    ),
    MeshTemplate(
        "sink/pedestal", "sink", sink_pedestal, (0.5, 0.4, 0.82), (0.62, 0.5, 0.9), ("porcelain",)
    ),
    MeshTemplate(
        "sink/kitchen",
        "sink",
        sink_kitchen,
        (0.8, 0.6, 0.88),
        (1.0, 0.65, 0.92),
        ("stone", "metal", "stone_dark"),
    ),
    MeshTemplate(
        "counter/l_shaped",
        "counter",
        counter_l_shaped,
        (1.8, 1.45, 0.88),
        (2.4, 1.9, 0.92),
        ("stone", "wood_light", "stone_dark"),
    ),
    MeshTemplate("sofa/curved", "sofa", sofa_curved, (2.0, 0.85, 0.8), (2.5, 1.05, 0.92), FABRICS),
)
