"""What every importer shares: objects as collision parts (convex pieces, CoACD where a mesh is
not convex, solid slabs for flat pieces), the checks every input gets (categories, upright
furniture, the output folder, the mapping file), and the imported objects written as a fenced
bundle on a floor slab with the input's provenance."""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import trimesh

from mjnav.categories import (
    CATEGORIES,
    CATEGORY_ID,
    UnknownCategoryError,
    category_id,
    resolve_category,
)
from mjnav.errors import BundleError, ConfigError, MeshImportError
from mjnav.importers.mesh_io import (
    palette_visuals,
)
from mjnav.scene.bundle import BundleConfig, SceneDescription, write_bundle
from mjnav.scene.decompose import (
    CoacdConfig,
    decompose,
    decompose_components,
    is_solid,
    thicken,
)
from mjnav.scene.objects import SceneObject
from mjnav.scene.parts import FurnitureModel, Part, box, model_from_parts

CONVERTER_VERSION = "convert-1"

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
    anchor = footprint_anchor(*mesh.bounds)
    mesh.apply_translation(-anchor)
    return anchor


def footprint_anchor(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(3,) the footprint centre at the bottom of the box ``lo`` – ``hi``: an object's origin."""
    return np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])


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


def write_imported(
    path: Path,
    mode: str,
    objects: list[SceneObject],
    output: str | Path,
    bundle_cfg: BundleConfig | None,
    rect: tuple[float, float, float, float] | None = None,
    **source,
) -> Path:
    """The imported ``objects`` on their fenced floor slab, written as the bundle ``output``."""
    scene = floor_scene(path.stem, objects, source_record(path, mode, **source), rect=rect)
    return write_bundle(scene, output, bundle_cfg or import_bundle_config())


def warn_unknown(path: Path, names: list[str], what: str) -> None:
    if names:
        warnings.warn(
            f"{path.name}: {len(names)} {what} names match no category and became 'other': "
            f"{', '.join(names)}; rename them or pass categories=<json {{name: category}}>",
            stacklevel=3,
        )


def check_output(output: str | Path, bundle_cfg: BundleConfig | None) -> None:
    """BundleError before any work when ``output`` exists and overwrite is off."""
    out = Path(output).resolve()
    if out.exists() and not (bundle_cfg and bundle_cfg.overwrite):
        raise BundleError(f"{out} exists; choose another output folder or set overwrite=true")


def source_record(path: Path, mode: str, **extra) -> dict:
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {
        "converter": CONVERTER_VERSION,
        "mode": mode,
        "input": str(path.resolve()),
        "input_sha256": digest,
        **extra,
    }


def load_mapping(mapping_file: str | Path | None) -> dict[str, str]:
    """A JSON object {node name: category}; ConfigError naming the file when it is not one."""
    if mapping_file is None:
        return {}
    path, form = Path(mapping_file), '{"node name": "category"}'
    if not path.is_file():
        raise ConfigError(f"categories={path}: file does not exist; give a JSON file {form}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"categories={path} is not valid JSON ({e}); write {form}") from None
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise ConfigError(f"categories={path} must be a JSON object of strings {form}")
    bad = sorted(f"{k}→{v}" for k, v in data.items() if v not in CATEGORY_ID)
    if bad:
        raise ConfigError(
            f"categories={path}: {', '.join(bad)}: not categories; use one of: {', '.join(CATEGORIES)}"
        )
    return data


def group_category(group: str, members: list, extra: dict[str, str]) -> str | None:
    """The category of an object (a glTF node, an MJCF body): its own name first, then its
    members' (mesh nodes', geoms') ``name``."""
    for candidate in [group, *(m.name for m in members)]:
        category = resolve_category(candidate, extra)
        if category is not None:
            return category
    return None


def read_json_input(path: Path):
    """The content of a JSON input; ConfigError naming the file when it is absent or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"input={path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(f"input={path}: not valid JSON ({e})") from None


def rotated_part(part: Part, rotation: np.ndarray) -> Part:
    """``part`` turned by the proper rotation ``rotation`` (3, 3) about the object frame's
    origin: a primitive stays one where the turn keeps it axis-aligned (a signed permutation of
    the axes; a cylinder's axis stays vertical), else it becomes the convex hull of its points."""
    rot = np.asarray(rotation, float)
    pos = rot @ part.pos
    if part.kind == "mesh":
        return Part("mesh", part.size, pos, part.vertices @ rot.T)
    permutation = np.allclose(np.abs(rot), np.round(np.abs(rot)), atol=1e-9)
    if permutation and part.kind in ("box", "ellipsoid"):
        return Part(part.kind, np.abs(np.round(rot)) @ part.size, pos)
    if permutation and part.kind == "cylinder" and np.isclose(abs(rot[2, 2]), 1.0):
        return Part("cylinder", part.size, pos)
    return Part("mesh", part.size, pos, part.points() @ rot.T)


def rotated_model(model: FurnitureModel, rotation: np.ndarray) -> tuple[FurnitureModel, np.ndarray]:
    """``model`` turned by ``rotation`` (3, 3) and recentred (footprint centre at x = y = 0,
    bottom at z = 0); returns it with (3,) where its new origin lies in the turned frame (the
    object's position is the turned origin's plus this)."""
    rot = np.asarray(rotation, float)
    parts = [rotated_part(p, rot) for p in model.parts]
    pts = np.concatenate([p.points() for p in parts])
    anchor = footprint_anchor(pts.min(0), pts.max(0))
    parts = [
        replace(p, pos=p.pos - anchor, vertices=None if p.vertices is None else p.vertices - anchor)
        for p in parts
    ]
    transform = np.eye(4)
    transform[:3, :3], transform[:3, 3] = rot, -anchor
    visuals = {}
    for material, mesh in model.visuals.items():
        mesh = mesh.copy()
        mesh.apply_transform(transform)
        visuals[material] = mesh
    info = dict(model.info)
    turned = FurnitureModel(model.category, model.template, visuals, parts, model.decomposed, info)
    return turned, anchor
