"""A whole-room mesh without labels (a scan) → ``structure`` whose inside stays navigable: its
collision is boxes extruded from an occupancy raster of a height band."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from mjnav.errors import MeshImportError
from mjnav.importers.core import (
    check_output,
    write_imported,
)
from mjnav.importers.mesh_io import (
    load_mesh,
    palette_visuals,
)
from mjnav.scene.bundle import BundleConfig
from mjnav.scene.decompose import (
    merge_cells,
)
from mjnav.scene.objects import SceneObject
from mjnav.scene.parts import FurnitureModel, box


def floor_height(mesh: trimesh.Trimesh, bin_m: float = 0.02, min_share: float = 0.25) -> float:
    """The height of the lowest large horizontal surface that faces up (the floor): the lowest
    ``bin_m`` band of heights whose upward faces cover ``min_share`` of the mesh's footprint;
    the mesh's lowest point when there is none."""
    lo = float(mesh.bounds[0, 2])
    up = mesh.face_normals[:, 2] > 0.95
    if not up.any():
        return lo
    z = mesh.triangles_center[up, 2]
    area = mesh.area_faces[up]
    bins = np.floor((z - lo) / bin_m).astype(int)
    totals = np.bincount(bins, weights=area)
    footprint = float(np.prod(mesh.extents[:2]))
    large = np.flatnonzero(totals >= min_share * footprint)
    if not len(large):
        return lo
    in_bin = bins == large[0]
    return float(np.average(z[in_bin], weights=area[in_bin]))


def band_occupancy(
    mesh: trimesh.Trimesh,
    origin: np.ndarray,
    shape: tuple[int, int],
    cell_m: float,
    band_m: tuple[float, float],
) -> np.ndarray:
    """(R, C) bool, row = y: cells where the mesh's surface passes between heights ``band_m``
    (m above z = 0). The band is cut out of the mesh and subdivided to edges under cell_m / 2,
    so every surface in it leaves a vertex in each cell it crosses."""
    lo, hi = band_m
    band = trimesh.intersections.slice_mesh_plane(mesh, [0, 0, 1], [0, 0, lo])
    if band is not None and len(band.faces):
        band = trimesh.intersections.slice_mesh_plane(band, [0, 0, -1], [0, 0, hi])
    occupied = np.zeros(shape, dtype=bool)
    if band is None or len(band.faces) == 0:
        return occupied
    vertices, _ = trimesh.remesh.subdivide_to_size(
        band.vertices, band.faces, max_edge=cell_m / 2, max_iter=30
    )
    cols, rows = np.floor((vertices[:, :2] - origin) / cell_m).astype(int).T
    keep = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    occupied[rows[keep], cols[keep]] = True
    return occupied


def import_room_mesh(
    path: str | Path,
    output: str | Path,
    unit_scale: float = 1.0,
    up_axis: str = "z",
    bundle_cfg: BundleConfig | None = None,
    cell_m: float = 0.05,
    band_m: tuple[float, float] = (0.05, 1.8),
) -> Path:
    """A whole-room mesh (a scan, no labels) → one ``structure`` object (:func:`room_structure`);
    the room's floor is the mesh's bounding-box footprint, fenced (an open side of a scan
    cannot be driven through)."""
    path = Path(path)
    check_output(output, bundle_cfg)
    mesh = load_mesh(path, unit_scale, up_axis, warn_open=False)  # no CoACD here
    obj, rect = room_structure(mesh, path.name, cell_m, band_m)
    common = dict(unit_scale=unit_scale, up_axis=up_axis, **obj.model.info)
    return write_imported(path, "room", [obj], output, bundle_cfg, rect=rect, **common)


def room_structure(
    mesh: trimesh.Trimesh,
    source: str,
    cell_m: float = 0.05,
    band_m: tuple[float, float] = (0.05, 1.8),
    object_id: int = 1,
) -> tuple[SceneObject, tuple[float, float, float, float]]:
    """A room mesh in MuJoCo's frame (moved in place so its floor — the lowest large upward
    horizontal surface, :func:`floor_height` — is at z = 0) → (the ``structure`` object, the
    floor rectangle x0, y0, x1, y1). The mesh is the object's visual; its collision is boxes from
    the floor to ``band_m[1]`` over every cell of ``cell_m`` where the surface passes through the
    height band ``band_m``, so the room's inside stays navigable. The shift is in the model's
    ``info.floor_shift_m``."""
    floor_z = floor_height(mesh)  # a thick floor slab's top, not its underside
    mesh.apply_translation([0.0, 0.0, -floor_z])
    lo, hi = mesh.bounds[:, :2]
    shape = tuple(int(v) for v in np.ceil((hi - lo) / cell_m)[::-1])
    occupied = band_occupancy(mesh, lo, shape, cell_m, band_m)
    parts = [
        box(
            lo[0] + (c0 + c1) / 2 * cell_m,
            lo[1] + (r0 + r1) / 2 * cell_m,
            0.0,
            (c1 - c0) * cell_m,
            (r1 - r0) * cell_m,
            band_m[1],
        )
        for r0, r1, c0, c1 in merge_cells(occupied)
    ]
    if not parts:
        raise MeshImportError(
            f"{source}: no surface between {band_m[0]} and {band_m[1]} m above its floor; check "
            "up_axis and unit_scale"
        )
    visuals = palette_visuals(mesh, "wall")  # a scan's colours, to the nearest palette colour
    info = {
        "cells": int(occupied.sum()),
        "cell_m": cell_m,
        "band_m": list(band_m),
        "floor_shift_m": round(-floor_z, 4),
    }
    model = FurnitureModel("structure", "imported/room", visuals, parts, info=info)
    obj_info = {"kind": "room_mesh", "source": source, "materials": sorted(visuals)}
    obj = SceneObject(object_id, "structure", model, np.zeros(3), info=obj_info)
    return obj, tuple(round(float(v), 4) for v in (*lo, *hi))


MODE = "room"


def detect(path: Path, cfg) -> bool:
    """A file named as a room or a scan."""
    return any(word in path.stem.lower() for word in ("room", "scan"))


def convert(cfg, bundle_cfg: BundleConfig) -> Path:
    return import_room_mesh(
        cfg.input, cfg.output, unit_scale=cfg.unit_scale, up_axis=cfg.up_axis, bundle_cfg=bundle_cfg
    )
