"""Importing the user's meshes and scenes as scene bundles (``tools/convert.py``).

Three kinds of input:

* one mesh (OBJ, GLB/glTF, STL, PLY) → one object standing on a floor slab
  (:func:`import_mesh_file`);
* a glTF/GLB scene whose nodes are objects → one object per node, categories from node names
  (:func:`import_gltf_scene`);
* a whole-room mesh without labels (a scan) → ``structure`` whose inside stays navigable: its
  collision is boxes extruded from an occupancy raster of a height band (:func:`import_room_mesh`).

Frames: see :mod:`mjnav.scene.mesh_io` (glTF (x, y, z) → MuJoCo (-x, z, y) with ``up_axis="y"``).
Scene imports keep the file's x, y and shift z so the lowest object stands at z = 0. Every object's
rotation is baked into its model (yaw 0).
"""

from __future__ import annotations

import hashlib
import json
import sys
import warnings
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import trimesh

from mjnav.categories import (
    CATEGORIES,
    CATEGORY_ID,
    UnknownCategoryError,
    category_id,
    resolve_category,
    resolve_category_or_other,
)
from mjnav.errors import BundleError, ConfigError, MeshImportError, MjnavError
from mjnav.files import OutputLock
from mjnav.scene.bundle import BundleConfig, SceneDescription, write_bundle
from mjnav.scene.decompose import (
    CoacdConfig,
    decompose,
    decompose_components,
    is_solid,
    merge_cells,
    thicken,
)
from mjnav.scene.mesh_io import (
    GLTF_SUFFIXES,
    SUPPORTED_SUFFIXES,
    MeshNode,
    check_scale,
    check_unit_scale,
    clean_mesh,
    count_mesh_nodes,
    load_mesh,
    load_nodes,
    palette_visuals,
    up_axis_matrix,
)
from mjnav.scene.mjcf_import import check_collision_mode, collision_hulls, load_mjcf
from mjnav.scene.objects import SceneObject
from mjnav.scene.parts import FurnitureModel, Part, box, model_from_parts

CONVERTER_VERSION = "convert-1"
MODES = ("auto", "mesh", "scene", "room", "mjcf", "procthor")
USAGE = "python tools/convert.py input=<file> output=<bundle dir> [category=…] [unit_scale=…]"
FLOOR_MARGIN_M = 1.5
CONVEX_VOLUME_TOL = 0.01  # a mesh within 1 % of its hull's volume is kept as one convex part
DEFAULT_MATERIAL = "wood_mid"
CATEGORY_MATERIAL: dict[str, str] = {
    "chair": "wood_mid",
    "door": "door_frame",
    "table": "wood_light",
    "cushion": "fabric_beige",
    "sofa": "fabric_grey",
    "bed": "linen",
    "plant": "leaves",
    "sink": "porcelain",
    "toilet": "porcelain",
    "tv_monitor": "black",
    "shower": "ceramic_white",
    "bathtub": "porcelain",
    "counter": "stone",
    "appliances": "metal",
    "structure": "wall",
    "free-space": "floor",
    "picture": "art_mixed",
    "cabinet": "wood_white",
    "chest_of_drawers": "wood_mid",
    "stool": "wood_dark",
    "towel": "towel_white",
    "fireplace": "brick",
    "gym_equipment": "metal_dark",
    "seating": "wood_dark",
    "clothes": "clothes_mixed",
}


# Heights (m) that furniture of these categories stands; an import whose height is outside while
# one of its horizontal extents is inside lies flat or on its back (a wrong up_axis)
UPRIGHT_HEIGHT_M: dict[str, tuple[float, float]] = {
    "chair": (0.7, 1.2),
    "sofa": (0.6, 1.1),
    "bed": (0.3, 1.4),
    "table": (0.4, 1.1),
    "toilet": (0.6, 0.95),
    "stool": (0.35, 0.85),
    "cabinet": (0.4, 2.4),
    "bathtub": (0.4, 0.75),
    "counter": (0.8, 1.0),
    "chest_of_drawers": (0.5, 1.5),
    "shower": (1.9, 2.5),
    "fireplace": (0.8, 1.6),
    "seating": (0.4, 1.1),
}


def check_upright(extents: np.ndarray, category: str, source: str, up_axis: str) -> None:
    """Warn when an object of ``category`` looks like it lies flat or on its back."""
    if category not in UPRIGHT_HEIGHT_M:
        return
    lo, hi = UPRIGHT_HEIGHT_M[category]
    inside = [bool(lo <= float(e) <= hi) for e in extents]
    if not inside[2] and (inside[0] or inside[1]):
        other = "z" if up_axis == "y" else "y"
        warnings.warn(
            f"{source}: a {category} {extents[2]:.2f} m tall (extents {np.round(extents, 2)} m) "
            f"lies flat or on its back — a {category} stands {lo}–{hi} m; if the file is "
            f"{other.upper()}-up pass up_axis={other} (or check unit_scale)",
            stacklevel=3,
        )


# --- models -----------------------------------------------------------------------------------


IMPORT_COACD = {
    "components": True,
    "mcts_iterations": 20,
    "mcts_nodes": 10,
    "resolution": 500,
    "max_convex_hull": 16,
    "timeout_s": 15.0,  # per mesh: pieces CoACD has not finished by then become voxel boxes
}


def import_coacd_config(**overrides) -> CoacdConfig:
    """The importer's decomposition settings: pieces first (hulls for the near-convex ones, boxes
    for sheets), CoACD at a cheaper search for the rest, within a time budget per mesh (see
    :mod:`mjnav.scene.decompose`; measured in docs/scenes.md)."""
    return CoacdConfig(**{**IMPORT_COACD, **overrides})


def checked_category(name: str) -> str:
    """``name`` if it is one of the 27 categories, else ConfigError listing them."""
    try:
        category_id(name)
    except UnknownCategoryError:
        hint = resolve_category(name)
        raise ConfigError(
            f"category='{name}' is not a category; use one of: {', '.join(CATEGORIES)}"
            + (f" (did you mean category={hint}?)" if hint else "")
        ) from None
    return name


def recentre(mesh: trimesh.Trimesh) -> np.ndarray:
    """Move ``mesh`` in place so its footprint centre is at x = y = 0 and its bottom at z = 0;
    returns (3,) where that point was, m."""
    lo, hi = mesh.bounds
    anchor = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    mesh.apply_translation(-anchor)
    return anchor


def _convex_part(mesh: trimesh.Trimesh) -> Part | None:
    """The mesh as one exact convex part (a box primitive when it is an axis-aligned box)."""
    if not mesh.is_watertight or not is_solid(mesh.vertices):
        return None  # (a closed but flat surface, a double-sided plate, has no solid hull)
    hull = mesh.convex_hull
    if abs(mesh.volume) < (1 - CONVEX_VOLUME_TOL) * hull.volume:
        return None
    return hull_part(hull.vertices)


def hull_part(vertices: np.ndarray) -> Part:
    """A convex part from hull vertices: a box primitive when they are an axis-aligned box's
    8 corners (MuJoCo collides boxes fastest), else a mesh part."""
    v = np.asarray(vertices, float)
    lo, hi = v.min(0), v.max(0)
    corners = np.all(np.isclose(v, lo, atol=1e-6) | np.isclose(v, hi, atol=1e-6))
    if len(v) == 8 and corners and len(np.unique(np.round(v, 6), axis=0)) == 8:
        return Part("box", hi - lo, (lo + hi) / 2)
    return Part("mesh", np.zeros(3), np.zeros(3), v)


def solid_parts(hulls: list[np.ndarray], thickness_m: float, name: str) -> list[Part]:
    """Convex parts from hull vertices, each a solid: a flat or collinear one is thickened to
    ``thickness_m`` (qhull and MuJoCo refuse hulls without volume), one without finite points
    is dropped with a warning."""
    parts = []
    for h in hulls:
        h = np.asarray(h, float).reshape(-1, 3)
        h = h[np.isfinite(h).all(1)]
        if len(h) == 0:
            warnings.warn(f"{name}: a collision part without points was dropped", stacklevel=2)
            continue
        parts.append(hull_part(h if is_solid(h) else thicken(h, thickness_m)))
    if not parts:
        raise MeshImportError(
            f"{name}: no solid collision part is left; check the file's scale and geometry"
        )
    return parts


def mesh_to_model(
    mesh: trimesh.Trimesh, category: str, coacd_cfg: CoacdConfig | None = None, name: str = "mesh"
) -> FurnitureModel:
    """A furniture model from a mesh in metres: recentred (footprint centre at x = y = 0, bottom
    at z = 0); one exact convex part if the mesh is convex, else CoACD's parts (cached).

    Visual materials: the mesh's face colours mapped to the nearest palette colour, or the
    category's default material. Raises DecompositionError naming ``name`` if CoACD fails.
    """
    mesh = mesh.copy()
    anchor = recentre(mesh)
    coacd_cfg = coacd_cfg or import_coacd_config()
    part = _convex_part(mesh)
    report = None
    if part is not None:
        parts, decomposed = [part], False
    else:
        if coacd_cfg.components:
            hulls, report = decompose_components(mesh, coacd_cfg, name)
        else:
            hulls = decompose(mesh, coacd_cfg, name)
        parts = solid_parts(hulls, coacd_cfg.min_thickness_m, name)
        decomposed = True
    visuals = palette_visuals(mesh, CATEGORY_MATERIAL.get(category, DEFAULT_MATERIAL))
    info = {
        "source": name,
        "triangles": int(len(mesh.faces)),
        "watertight": bool(mesh.is_watertight),
        "anchor": [float(v) for v in anchor],  # where the recentred origin was, m
    }
    if report is not None:
        info["decomposition"] = report.as_dict()
    return FurnitureModel(category, f"imported/{name}", visuals, parts, decomposed, info)


# --- scenes -----------------------------------------------------------------------------------


def _rect_polygon(rect: tuple[float, float, float, float]) -> list[list[float]]:
    x0, y0, x1, y1 = rect
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def _objects_rect(objects: list[SceneObject], margin_m: float) -> tuple[float, float, float, float]:
    lo = np.min([o.aabb[0, :2] for o in objects], axis=0) - margin_m
    hi = np.max([o.aabb[1, :2] for o in objects], axis=0) + margin_m
    return tuple(round(float(v), 4) for v in (*lo, *hi))


def floor_scene(
    name: str,
    objects: list[SceneObject],
    source: dict,
    margin_m: float = FLOOR_MARGIN_M,
    rect: tuple[float, float, float, float] | None = None,
) -> SceneDescription:
    """``objects`` on a free-space floor slab (0.1 m thick, top at z = 0) covering their
    footprint plus ``margin_m`` (or ``rect``), as one room of type ``custom``, fenced at its
    edge by invisible walls (an agent cannot drive off it)."""
    rect = rect or _objects_rect(objects, margin_m)
    x0, y0, x1, y1 = rect
    slab = box((x0 + x1) / 2, (y0 + y1) / 2, -0.1, x1 - x0, y1 - y0, 0.1)
    floor_model = model_from_parts("free-space", "structure/floor", {"floor": [slab]})
    floor_id = max(o.id for o in objects) + 1
    floor = SceneObject(floor_id, "free-space", floor_model, np.zeros(3), info={"kind": "floor"})
    rooms = [{"id": 0, "type": "custom", "rect": list(rect), "polygon": _rect_polygon(rect)}]
    return SceneDescription(name, [*objects, floor], rooms, [], rect, source, fence=rect)


MIN_NAVIGABLE_M2 = 1.0


def import_bundle_config() -> BundleConfig:
    """The bundle settings of imports: refuse a bundle with under 1 m² navigable floor (a
    caller's own BundleConfig, e.g. ``bundle.min_navigable_m2=0``, is used as given)."""
    return BundleConfig(min_navigable_m2=MIN_NAVIGABLE_M2)


def _write_imported(
    path: Path,
    mode: str,
    objects: list[SceneObject],
    output: str | Path,
    bundle_cfg: BundleConfig | None,
    rect: tuple[float, float, float, float] | None = None,
    **source,
) -> Path:
    """The imported ``objects`` on their fenced floor slab, written as the bundle ``output``."""
    scene = floor_scene(path.stem, objects, _source(path, mode, **source), rect=rect)
    return write_bundle(scene, output, bundle_cfg or import_bundle_config())


def _warn_unknown(path: Path, names: list[str], what: str) -> None:
    if names:
        warnings.warn(
            f"{path.name}: {len(names)} {what} names match no category and became 'other': "
            f"{', '.join(names)}; rename them or pass mapping=<json {{name: category}}>",
            stacklevel=3,
        )


def check_output(output: str | Path, bundle_cfg: BundleConfig | None) -> None:
    """BundleError before any work when ``output`` exists and overwrite is off."""
    out = Path(output).resolve()
    if out.exists() and not (bundle_cfg and bundle_cfg.overwrite):
        raise BundleError(f"{out} exists; choose another output folder or set overwrite=true")


def _source(path: Path, mode: str, **extra) -> dict:
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {
        "converter": CONVERTER_VERSION,
        "mode": mode,
        "input": str(path.resolve()),
        "input_sha256": digest,
        **extra,
    }


def import_mesh_file(
    path: str | Path,
    output: str | Path,
    category: str | None = None,
    unit_scale: float = 1.0,
    up_axis: str = "z",
    coacd_cfg: CoacdConfig | None = None,
    bundle_cfg: BundleConfig | None = None,
) -> Path:
    """One mesh file → a bundle with one object on a floor slab (footprint + 1.5 m each side).

    ``category``: one of the 27 categories, or None to resolve it from the file name ("other"
    with a warning when nothing matches). ``unit_scale``: metres per file unit.
    """
    path = Path(path)
    check_output(output, bundle_cfg)
    if category:
        checked_category(category)
    mesh = load_mesh(path, unit_scale, up_axis)
    category = category or resolve_category_or_other(path.stem)
    check_upright(mesh.extents, category, str(path), up_axis)
    model = mesh_to_model(mesh, category, coacd_cfg, path.stem)
    obj = SceneObject(1, category, model, np.zeros(3), room_id=0, info={"source": path.name})
    common = dict(unit_scale=unit_scale, up_axis=up_axis, category=category)
    return _write_imported(path, "mesh", [obj], output, bundle_cfg, **common)


def load_mapping(mapping_file: str | Path | None) -> dict[str, str]:
    """A JSON object {node name: category}; ConfigError naming the file when it is not one."""
    if mapping_file is None:
        return {}
    path, form = Path(mapping_file), '{"node name": "category"}'
    if not path.is_file():
        raise ConfigError(f"mapping={path}: file does not exist; give a JSON file {form}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"mapping={path} is not valid JSON ({e}); write {form}") from None
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise ConfigError(f"mapping={path} must be a JSON object of strings {form}")
    bad = sorted(f"{k}→{v}" for k, v in data.items() if v not in CATEGORY_ID)
    if bad:
        raise ConfigError(
            f"mapping={path}: {', '.join(bad)}: not categories; use one of: {', '.join(CATEGORIES)}"
        )
    return data


def _group_category(group: str, members: list, extra: dict[str, str]) -> str | None:
    """The category of an object (a glTF node, an MJCF body): its own name first, then its
    members' (mesh nodes', geoms') ``name``."""
    for candidate in [group, *(m.name for m in members)]:
        category = resolve_category(candidate, extra)
        if category is not None:
            return category
    return None


def import_gltf_scene(
    path: str | Path,
    output: str | Path,
    mapping_file: str | Path | None = None,
    unit_scale: float = 1.0,
    up_axis: str = "y",
    coacd_cfg: CoacdConfig | None = None,
    bundle_cfg: BundleConfig | None = None,
) -> Path:
    """A glTF/GLB scene → one object per top-level node (its descendants' meshes grouped under
    it), placed by the nodes' world transforms; category from the node name (``mapping_file``
    entries first), unknown names → ``other`` with one warning listing them.
    """
    path = Path(path)
    check_output(output, bundle_cfg)
    extra = load_mapping(mapping_file)
    groups: dict[str, list[MeshNode]] = {}
    for node in load_nodes(path, unit_scale, up_axis):
        groups.setdefault(node.group, []).append(node)
    if not groups:
        raise MeshImportError(f"{path} contains no triangle mesh; export the scene with its meshes")
    items, unknown = [], []
    for group, members in groups.items():
        mesh = trimesh.util.concatenate([m.mesh for m in members])
        category = _group_category(group, members, extra)
        items.append((group, category, clean_mesh(mesh, f"{path}: node '{group}'")))
    footprint = _footprint_area(np.array([[m.bounds[0], m.bounds[1]] for *_, m in items]))
    floor_z = min(m.bounds[0, 2] for *_, m in items)
    for k, (group, category, mesh) in enumerate(items):
        if category is None and is_floor_slab(mesh, footprint, floor_z):
            items[k] = (group, "free-space", mesh)  # walked on, never an obstacle
        elif category is None:
            unknown.append(group)
            items[k] = (group, "other", mesh)
        elif category not in ("free-space", "structure"):
            check_upright(mesh.extents, category, f"{path.name}: node '{group}'", up_axis)
    _warn_unknown(path, unknown, "node")
    open_nodes = [g for g, _, m in items if not m.is_watertight]
    if open_nodes:
        names = ", ".join(open_nodes)
        warnings.warn(
            f"{path.name}: not closed (holes closed before CoACD, sheets as boxes): {names}",
            stacklevel=2,
        )
    solid = [m.bounds[0, 2] for _, c, m in items if c != "free-space"]
    floor_z = float(min(solid or [m.bounds[0, 2] for *_, m in items]))
    bounds = np.array([[m.bounds[0], m.bounds[1]] for *_, m in items])
    check_scale(bounds[:, 1].max(0) - bounds[:, 0].min(0), str(path), unit_scale)
    objects = []
    for k, (group, category, mesh) in enumerate(items, start=1):
        mesh.apply_translation([0.0, 0.0, -floor_z])
        model = mesh_to_model(mesh, category, coacd_cfg, f"{path.stem}/{group}")
        anchor = np.array(model.info["anchor"], float)
        objects.append(SceneObject(k, category, model, anchor, room_id=0, info={"node": group}))
    return _write_imported(
        path,
        "scene",
        objects,
        output,
        bundle_cfg,
        unit_scale=unit_scale,
        up_axis=up_axis,
        floor_shift_m=-floor_z,
        mapping=str(mapping_file) if mapping_file else None,
    )


def _footprint_area(bounds: np.ndarray) -> float:
    """Area (m²) of the xy bounding box of (N, 2, 3) bounds."""
    lo, hi = bounds[:, 0, :2].min(0), bounds[:, 1, :2].max(0)
    return float(np.prod(hi - lo))


def is_floor_slab(mesh: trimesh.Trimesh, footprint_m2: float, floor_z: float) -> bool:
    """A node that is the floor: at the scene's bottom, at most 0.3 m thick, covering at least
    half of the scene's footprint with an upward horizontal surface."""
    if mesh.bounds[0, 2] > floor_z + 0.05 or mesh.extents[2] > 0.3:
        return False
    up = mesh.face_normals[:, 2] > 0.95
    return float(mesh.area_faces[up].sum()) >= 0.5 * footprint_m2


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


def import_mjcf(
    path: str | Path,
    output: str | Path,
    mapping_file: str | Path | None = None,
    unit_scale: float = 1.0,
    up_axis: str = "z",
    collision: str = "keep",
    coacd_cfg: CoacdConfig | None = None,
    bundle_cfg: BundleConfig | None = None,
) -> Path:
    """An MJCF model → one object per top-level body (see :mod:`mjnav.scene.mjcf_import`):
    visuals from its visible geoms, collision kept as MuJoCo's (``collision=keep``) or
    decomposed from the visuals (``decompose``, or where a body has no collision geom)."""
    path = Path(path)
    check_collision_mode(collision)
    check_output(output, bundle_cfg)
    extra = load_mapping(mapping_file)
    groups: dict[str, list] = {}
    for geom in load_mjcf(path, unit_scale, up_axis):
        groups.setdefault(geom.group, []).append(geom)
    items, unknown = [], []
    for group, geoms in groups.items():
        category = _group_category(group, geoms, extra)  # the body's name, then its geoms'
        if category is None:
            unknown.append(group)
        shown = [g for g in geoms if g.visual] or geoms
        visual = trimesh.util.concatenate([g.mesh for g in shown])
        visual = clean_mesh(visual, f"{path}: body '{group}'")
        hulls = collision_hulls(geoms) if collision == "keep" else []
        items.append((group, category or "other", visual, hulls))
    _warn_unknown(path, unknown, "body")
    bottoms = [
        min([v.bounds[0, 2], *(h[:, 2].min() for h in hulls)])
        for _, c, v, hulls in items
        if c != "free-space"
    ]
    floor_z = float(min(bottoms or [v.bounds[0, 2] for _, _, v, _ in items]))
    objects = []
    for k, (group, category, visual, hulls) in enumerate(items, start=1):
        visual.apply_translation([0.0, 0.0, -floor_z])
        name = f"{path.stem}/{group}"
        if hulls:
            check_upright(visual.extents, category, f"{path.name}: body '{group}'", up_axis)
            anchor = recentre(visual)
            parts = [hull_part(h - anchor - [0.0, 0.0, floor_z]) for h in hulls]
            material = CATEGORY_MATERIAL.get(category, DEFAULT_MATERIAL)
            info = {"source": name, "triangles": int(len(visual.faces)), "collision": "kept"}
            info["anchor"] = [float(v) for v in anchor]
            model = FurnitureModel(
                category, f"imported/{name}", palette_visuals(visual, material), parts, False, info
            )
        else:
            model = mesh_to_model(visual, category, coacd_cfg, name)
            anchor = np.array(model.info["anchor"], float)
        objects.append(SceneObject(k, category, model, anchor, room_id=0, info={"body": group}))
    return _write_imported(
        path,
        "mjcf",
        objects,
        output,
        bundle_cfg,
        unit_scale=unit_scale,
        up_axis=up_axis,
        collision=collision,
        floor_shift_m=-floor_z,
        mapping=str(mapping_file) if mapping_file else None,
    )


# --- rooms ------------------------------------------------------------------------------------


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
    """A whole-room mesh (a scan, no labels) → one ``structure`` object: the mesh is its visual;
    its collision is boxes from the floor (the lowest large upward horizontal surface, moved to
    z = 0: :func:`floor_height`) to ``band_m[1]`` over every cell of ``cell_m`` where the surface
    passes through the height band ``band_m``. The room's floor is the mesh's bounding-box
    footprint, fenced (an open side of a scan cannot be driven through)."""
    path = Path(path)
    check_output(output, bundle_cfg)
    mesh = load_mesh(path, unit_scale, up_axis, warn_open=False)  # no CoACD here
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
            f"{path}: no surface between {band_m[0]} and {band_m[1]} m above its floor; check "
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
    obj_info = {"kind": "room_mesh", "source": path.name, "materials": sorted(visuals)}
    obj = SceneObject(1, "structure", model, np.zeros(3), info=obj_info)
    rect = tuple(round(float(v), 4) for v in (*lo, *hi))
    common = dict(unit_scale=unit_scale, up_axis=up_axis, **info)
    return _write_imported(path, "room", [obj], output, bundle_cfg, rect=rect, **common)


# --- the convert tool -------------------------------------------------------------------------


@dataclass
class ConvertConfig:
    """Schema of ``conf/convert.yaml``: which file to convert, how, and where to."""

    input: str = "???"  # mesh or scene file: .obj .glb .gltf .stl .ply
    output: str = "???"  # bundle folder to create
    category: str | None = None  # mesh mode: None → from the file name
    unit_scale: float = 1.0  # metres per file unit (0.001 for mm, 0.01 for cm)
    up_axis: str = "z"  # "y" for glTF's convention, "z" for MuJoCo's
    mode: str = "auto"  # auto | mesh | scene | room
    mapping: str | None = None  # scene / mjcf mode: JSON {node or body name: category}
    collision: str = "keep"  # mjcf mode: keep the model's collision geoms, or decompose
    overwrite: bool = False
    coacd: CoacdConfig = field(default_factory=import_coacd_config)
    # procthor mode (a house JSON): AI2's procthor/databases/asset-database.json
    asset_db: str = ""
    children: bool = False  # procthor mode: also the objects on receptacles
    bundle: BundleConfig = field(default_factory=import_bundle_config)

    def validate(self) -> None:
        for name in ("input", "output"):
            if getattr(self, name) in ("", "???", None):
                raise ConfigError(f"{name} is required: {USAGE}")
        up_axis_matrix(self.up_axis)
        check_unit_scale(self.unit_scale)
        check_collision_mode(self.collision)
        if self.mode not in MODES:
            raise ConfigError(f"mode='{self.mode}' is not one of {', '.join(MODES)}")
        if self.category:
            checked_category(self.category)


def resolve_mode(cfg: ConvertConfig) -> str:
    """``cfg.mode``, or for ``auto``: ``category=`` given → mesh (one object of that category,
    whatever the file's nodes); an .xml file → mjcf; a glTF with more than one mesh node → scene;
    a name with "room" or "scan" → room; otherwise mesh. ConfigError when ``category=`` is given
    with a mode that has no single object to give it to."""
    path = Path(cfg.input)
    if cfg.category and cfg.mode in ("scene", "room", "mjcf"):
        raise ConfigError(
            f"category={cfg.category} names the one object of mode=mesh, but mode={cfg.mode} "
            + (
                "makes a room scan (structure)"
                if cfg.mode == "room"
                else "makes one object per node: pass mapping=<json {node name: category}> instead"
            )
        )
    if cfg.mode != "auto":
        return cfg.mode
    if path.suffix.lower() == ".json":
        return _json_mode(path)
    if cfg.category:
        return "mesh"
    if path.suffix.lower() == ".xml":
        return "mjcf"
    if path.suffix.lower() in GLTF_SUFFIXES and path.is_file() and count_mesh_nodes(path) > 1:
        return "scene"
    if any(word in path.stem.lower() for word in ("room", "scan")):
        return "room"
    return "mesh"


def _json_mode(path: Path) -> str:
    """The format of a JSON input, read from its content."""
    from mjnav.scene.procthor import is_procthor_house

    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"input={path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"input={path}: not valid JSON ({e})") from None
    if is_procthor_house(data):
        return "procthor"
    raise ConfigError(
        f"input={path}: a JSON file that is not a ProcTHOR house (rooms with floorPolygon, "
        "walls); the converter reads ProcTHOR houses, meshes, glTF scenes, MJCF and room scans"
    )


def run(cfg: ConvertConfig) -> Path:
    """Convert ``cfg.input`` into the bundle folder ``cfg.output``; returns its path. The run
    holds ``<output>.lock`` while it converts: a second conversion into it refuses. An input
    folder converts each of its files (:func:`convert_folder`)."""
    cfg = replace(cfg, up_axis=str(cfg.up_axis).lower())
    cfg.validate()
    if Path(cfg.input).is_dir():
        return convert_folder(cfg)
    with OutputLock(cfg.output, "convert", beside=True):
        return _convert(cfg)


FOLDER_SUFFIXES = (".json", *SUPPORTED_SUFFIXES, ".xml")


def convert_folder(cfg: ConvertConfig) -> Path:
    """Every convertible file of the folder ``cfg.input`` (house JSON, meshes, glTF scenes,
    MJCF) into ``cfg.output/<file stem>``, one bundle each, with a progress bar. Resumable:
    a bundle already there is kept (``overwrite=true`` makes it again), so a run killed midway
    goes on with the rest. A file that fails is reported (one line each, at the end) and the
    others are converted; ConfigError when any failed."""
    from tqdm import tqdm

    files = sorted(p for p in Path(cfg.input).iterdir() if p.suffix.lower() in FOLDER_SUFFIXES)
    if not files:
        raise ConfigError(
            f"input={cfg.input}: a folder with no file to convert ({', '.join(FOLDER_SUFFIXES)})"
        )
    out = Path(cfg.output)
    failed: list[str] = []
    done = 0
    for path in tqdm(files, desc="convert", unit="file"):
        dest = out / path.stem
        if (dest / "manifest.json").is_file() and not cfg.overwrite:
            done += 1
            continue
        one = replace(cfg, input=str(path), output=str(dest))
        try:
            with OutputLock(dest, "convert", beside=True):
                _convert(one)
            done += 1
        except (MjnavError, ValueError) as e:
            failed.append(f"{path.name}: {e}")
    for line in failed:
        print(f"failed: {line}", file=sys.stderr)
    if failed:
        raise ConfigError(
            f"{len(failed)} of {len(files)} files in {cfg.input} did not convert (listed above); "
            f"{done} bundles in {out}"
        )
    return out


def _convert(cfg: ConvertConfig) -> Path:
    bundle_cfg = replace(cfg.bundle, overwrite=cfg.overwrite or cfg.bundle.overwrite)
    mode = resolve_mode(cfg)
    if mode == "procthor":
        from mjnav.scene.procthor import import_procthor

        check_output(cfg.output, bundle_cfg)
        if not cfg.asset_db:
            raise ConfigError(
                f"{cfg.input} is a ProcTHOR house: give asset_db=<asset-database.json> "
                "(procthor/databases/ of allenai/procthor), for each asset's type and size"
            )
        return import_procthor(
            cfg.input,
            cfg.output,
            cfg.asset_db,
            load_mapping(cfg.mapping),
            children=cfg.children,
            bundle_cfg=bundle_cfg,
        )
    common = dict(unit_scale=cfg.unit_scale, up_axis=cfg.up_axis, bundle_cfg=bundle_cfg)
    if mode == "scene":
        return import_gltf_scene(cfg.input, cfg.output, cfg.mapping, coacd_cfg=cfg.coacd, **common)
    if mode == "room":
        return import_room_mesh(cfg.input, cfg.output, **common)
    if mode == "mjcf":
        return import_mjcf(
            cfg.input,
            cfg.output,
            cfg.mapping,
            collision=cfg.collision,
            coacd_cfg=cfg.coacd,
            **common,
        )
    return import_mesh_file(cfg.input, cfg.output, cfg.category, coacd_cfg=cfg.coacd, **common)


def summary(bundle_dir: str | Path) -> str:
    """One line about a bundle: objects, categories, collision parts."""
    manifest = json.loads((Path(bundle_dir) / "manifest.json").read_text())
    objects = manifest["objects"]
    counts = Counter(o["category"] for o in objects)
    cats = ", ".join(f"{c}×{n}" for c, n in sorted(counts.items()))
    parts = sum(o["num_parts"] for o in objects)
    mode = manifest["source"].get("mode")
    return f"{len(objects)} objects ({cats}), {parts} collision parts, mode {mode}"
