"""Importing MuJoCo models (MJCF ``.xml``) as scene bundles: ``tools/convert.py input=<model>.xml``.

The model is compiled with ``mujoco.MjSpec`` and posed by its kinematics (``mj_kinematics`` at
``qpos0``), so every geom's world frame is what MuJoCo itself would show. Then:

* **objects**: one per top-level body (a child of the worldbody), with all its descendants' geoms;
  each geom of the worldbody itself is an object of its own; planes (a floor) are dropped — the
  bundle brings its own floor. Categories come from the body's name, then its geoms' names
  (``categories=`` entries first), as for glTF scenes; unknown names → ``other`` with one warning.
* **visuals**: the geoms a viewer shows (alpha > 0, group ≤ 2), meshes and primitives alike, in
  their material's or own colour (mapped to the palette); a body with no visible geom shows its
  collision geoms.
* **collision** (``collision=keep``, default): each geom with ``contype`` or ``conaffinity`` set
  is kept as MuJoCo collides with it — a primitive as that primitive (a yaw-free box stays a box,
  anything rotated becomes its convex hull), a mesh as its convex hull. A body without collision
  geoms, or ``collision=decompose``, gets its visual mesh decomposed like any imported mesh.

Frames: MJCF is Z-up in metres by convention; ``unit_scale`` / ``up_axis`` still apply. The
scene is shifted so its lowest solid object stands at z = 0, like a glTF scene.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import trimesh

from mjnav.errors import ConfigError, MeshImportError
from mjnav.importers.core import (
    CATEGORY_MATERIAL,
    DEFAULT_MATERIAL,
    check_output,
    check_upright,
    group_category,
    hull_part,
    load_mapping,
    mesh_to_model,
    recentre,
    warn_unknown,
    write_imported,
)
from mjnav.importers.mesh_io import check_scale, clean_mesh, palette_visuals, to_mujoco_frame
from mjnav.scene.bundle import BundleConfig
from mjnav.scene.decompose import CoacdConfig
from mjnav.scene.objects import SceneObject
from mjnav.scene.parts import FurnitureModel

COLLISION_MODES = ("keep", "decompose")
_SKIPPED = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_HFIELD): "height field",
    int(mujoco.mjtGeom.mjGEOM_SDF): "SDF",
}


@dataclass
class MjcfGeom:
    """One geom of the model in the world frame (Z-up, metres after ``unit_scale``)."""

    name: str
    group: str  # the object it belongs to: its top-level body, or the geom itself
    body: str  # that body's name ('' for worldbody geoms)
    visual: bool
    collision: bool
    mesh: trimesh.Trimesh  # with face colours
    primitive: bool  # a box / sphere / cylinder / capsule / ellipsoid, not a mesh


def _geom_mesh(model: mujoco.MjModel, g: int) -> tuple[trimesh.Trimesh, bool]:
    """The geom's surface in its own frame, and whether it is a primitive."""
    kind, size = int(model.geom_type[g]), model.geom_size[g]
    G = mujoco.mjtGeom
    if kind == G.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        vertices = np.asarray(model.mesh_vert[v0 : v0 + nv], float)
        faces = np.asarray(model.mesh_face[f0 : f0 + nf], np.int64)
        return trimesh.Trimesh(vertices, faces, process=False), False
    if kind == G.mjGEOM_BOX:
        return trimesh.creation.box(2 * size), True
    if kind == G.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0]), True
    if kind == G.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24), True
    if kind == G.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[12, 12]), True
    if kind == G.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2)
        mesh.apply_scale(size)
        return mesh, True
    raise ValueError(f"geom type {kind}")


def _colour(model: mujoco.MjModel, g: int) -> np.ndarray:
    """(4,) uint8 RGBA as MuJoCo draws the geom: its material's colour, else its own."""
    mat = int(model.geom_matid[g])
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return np.clip(np.round(np.asarray(rgba) * 255), 0, 255).astype(np.uint8)


def load_mjcf(path: str | Path, unit_scale: float = 1.0, up_axis: str = "z") -> list[MjcfGeom]:
    """Every geom of an MJCF model, posed at ``qpos0``, in MuJoCo's frame; MeshImportError naming
    the file when MuJoCo cannot load or compile it."""
    path = Path(path)
    if not path.is_file():
        raise MeshImportError(f"MJCF file {path} does not exist; check the path")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = spec.compile()
    except (ValueError, mujoco.FatalError) as e:
        raise MeshImportError(
            f"{path}: MuJoCo cannot load this model ({str(e).strip().splitlines()[0]}); check it "
            "with `python -m mujoco.viewer --mjcf` or fix the element named there"
        ) from None
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    skipped: dict[str, int] = {}
    out = []
    for g in range(model.ngeom):
        kind = int(model.geom_type[g])
        if kind in _SKIPPED:
            skipped[_SKIPPED[kind]] = skipped.get(_SKIPPED[kind], 0) + 1
            continue
        body = int(model.geom_bodyid[g])
        while body and int(model.body_parentid[body]) != 0:
            body = int(model.body_parentid[body])
        name = model.geom(g).name or f"geom{g}"
        body_name = model.body(body).name if body else ""
        mesh, primitive = _geom_mesh(model, g)
        T = np.eye(4)
        T[:3, :3] = data.geom_xmat[g].reshape(3, 3)
        T[:3, 3] = data.geom_xpos[g]
        mesh.apply_transform(T)
        to_mujoco_frame(mesh, unit_scale, up_axis)
        colours = np.tile(_colour(model, g), (len(mesh.faces), 1))
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=colours)
        out.append(
            MjcfGeom(
                name=name,
                group=(body_name or f"body{body}") if body else name,
                body=body_name,
                visual=bool(model.geom_rgba[g][3] > 0 and model.geom_group[g] <= 2),
                collision=bool(model.geom_contype[g] or model.geom_conaffinity[g]),
                mesh=mesh,
                primitive=primitive,
            )
        )
    if skipped:
        warnings.warn(
            f"{path.name}: left out {', '.join(f'{n} {k}(s)' for k, n in skipped.items())} "
            "(the bundle has its own floor)",
            stacklevel=2,
        )
    if not out:
        raise MeshImportError(f"{path}: the model has no geoms with a surface to import")
    extent = np.max([g.mesh.bounds[1] for g in out], 0) - np.min([g.mesh.bounds[0] for g in out], 0)
    check_scale(extent, str(path), unit_scale)
    return out


def check_collision_mode(mode: str) -> None:
    if mode not in COLLISION_MODES:
        raise ConfigError(f"collision={mode!r}: use one of {', '.join(COLLISION_MODES)}")


def collision_hulls(geoms: list[MjcfGeom]) -> list[np.ndarray]:
    """The convex shapes MuJoCo collides these geoms with, as vertex arrays (world frame):
    a primitive's surface points, a mesh's convex hull."""
    return [np.asarray(g.mesh.convex_hull.vertices, float) for g in geoms if g.collision]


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
    """An MJCF model → one object per top-level body (see the module docstring):
    visuals from its visible geoms, collision kept as MuJoCo's (``collision=keep``) or
    decomposed from the visuals (``decompose``, or where a body has no collision geom)."""
    path = Path(path)
    check_collision_mode(collision)
    check_output(output, bundle_cfg)
    extra = load_mapping(mapping_file)
    items = _bodies(path, load_mjcf(path, unit_scale, up_axis), extra, collision)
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
            model, anchor = _kept_model(visual, hulls, category, name, floor_z)
        else:
            model = mesh_to_model(visual, category, coacd_cfg, name)
            anchor = np.array(model.info["anchor"], float)
        objects.append(SceneObject(k, category, model, anchor, room_id=0, info={"body": group}))
    return write_imported(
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


def _bodies(path: Path, geoms_of_model: list, extra: dict, collision: str) -> list[tuple]:
    """(body, category, visual mesh, collision hulls) of each object of the model: its geoms
    grouped by top-level body, the category from the body's name, then its geoms' (``other``,
    listed in one warning, where none matches)."""
    groups: dict[str, list] = {}
    for geom in geoms_of_model:
        groups.setdefault(geom.group, []).append(geom)
    items, unknown = [], []
    for group, geoms in groups.items():
        category = group_category(group, geoms, extra)  # the body's name, then its geoms'
        if category is None:
            unknown.append(group)
        shown = [g for g in geoms if g.visual] or geoms
        visual = trimesh.util.concatenate([g.mesh for g in shown])
        visual = clean_mesh(visual, f"{path}: body '{group}'")
        hulls = collision_hulls(geoms) if collision == "keep" else []
        items.append((group, category or "other", visual, hulls))
    warn_unknown(path, unknown, "body")
    return items


def _kept_model(visual, hulls, category: str, name: str, floor_z: float):
    """A body's model with its collision kept as MuJoCo's hulls (the visual recentred in place,
    the hulls moved with it), and where its origin lies."""
    anchor = recentre(visual)
    parts = [hull_part(h - anchor - [0.0, 0.0, floor_z]) for h in hulls]
    material = CATEGORY_MATERIAL.get(category, DEFAULT_MATERIAL)
    info = {"source": name, "triangles": int(len(visual.faces)), "collision": "kept"}
    info["anchor"] = [float(v) for v in anchor]
    model = FurnitureModel(
        category, f"imported/{name}", palette_visuals(visual, material), parts, False, info
    )
    return model, anchor


MODE = "mjcf"


def detect(path: Path, cfg) -> bool:
    """A MuJoCo model: an .xml file."""
    return path.suffix.lower() == ".xml"


def convert(cfg, bundle_cfg: BundleConfig) -> Path:
    return import_mjcf(
        cfg.input,
        cfg.output,
        cfg.categories,
        collision=cfg.collision,
        coacd_cfg=cfg.coacd,
        unit_scale=cfg.unit_scale,
        up_axis=cfg.up_axis,
        bundle_cfg=bundle_cfg,
    )
