"""Scene bundles: a house (or an imported scene) as MJCF built with ``mujoco.MjSpec``, plus its
manifest and grids, written atomically (temp folder, then rename).

Layout of a bundle folder::

    scene.xml        MJCF; meshes in assets/
    assets/*.obj     visual meshes (one per object and material) and convex collision parts
    manifest.json    objects, rooms, doors, geoms → objects, grids' metadata, versions, hashes
    grids.npz        navigation (bool, ≈5 cm), semantic (uint8, 0.1 m), view points per object
    preview.png      the semantic grid in the category palette, for people

Visual geoms: group 2, contype = conaffinity = 0. Collision geoms: group 3, never rendered.
Everything static lives in the worldbody (no bodies: ``mj_step`` 10–14 µs → 3.5 µs measured).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import mujoco
import numpy as np
import trimesh

from mjnav.categories import CATEGORIES, CATEGORY_ID
from mjnav.errors import BundleError
from mjnav.geometry import Body
from mjnav.scene import atlas
from mjnav.scene.grids import (
    GridSpec,
    grid_for_bounds,
    navigation_grid,
    obstacle_mask,
    semantic_grid,
    view_points,
)
from mjnav.scene.materials import PALETTE
from mjnav.scene.objects import SceneObject

BUNDLE_FORMAT = (
    3  # 2: atlas-textured visuals, 5 cm obstacle height; 3: view points not through walls
)
VISUAL_GROUP, COLLISION_GROUP = 2, 3


@dataclass
class BundleConfig:
    """How a scene becomes a bundle (``bundle.*`` overrides of tools/convert.py and
    tools/generate_houses.py; no YAML of its own)."""

    nav_cell_m: float = 0.05
    semantic_cell_m: float = 0.1
    body: Body = field(default_factory=Body)  # the agent the grids and view points are made for
    shadows: bool = False  # MuJoCo's 4096² shadow map cost ~10× in RGB fps on llvmpipe
    msaa_samples: int = 0
    znear_m: float = 0.01
    zfar_m: float = 50.0
    extra_lights: int = 1  # directional lights besides the headlight
    overwrite: bool = False
    min_navigable_m2: float = 0.0  # refuse a bundle with less navigable floor (imports: 1 m²)


@dataclass
class SceneDescription:
    """Everything a bundle is made from: objects, rooms, doors and provenance."""

    name: str
    objects: list[SceneObject]
    rooms: list[dict] = field(default_factory=list)  # {id, type, polygon, rect}
    doors: list[dict] = field(default_factory=list)  # {id, rooms, position, axis, width_m}
    bounds: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1
    source: dict = field(default_factory=dict)  # generator/converter, version, inputs' hashes
    # an invisible wall just outside this rectangle (x0, y0, x1, y1) that agents cannot cross:
    # imported objects and rooms have no walls of their own on every side
    fence: tuple[float, float, float, float] | None = None
    # the floor as rectangles (x0, y0, x1, y1), where rooms are not rectangles of their own
    # (an imported house's L-shaped rooms); None: each room's rect
    floors: list[tuple[float, float, float, float]] | None = None

    def floor_rects(self) -> list[tuple]:
        if self.floors is not None:
            return [tuple(r) for r in self.floors]
        return [tuple(r["rect"]) for r in self.rooms]


def _obj_text(mesh: trimesh.Trimesh, uv: np.ndarray | None = None) -> str:
    v = "\n".join(f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in mesh.vertices)
    if uv is None:
        f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces)
        return v + "\n" + f + "\n"
    vt = "\n".join(f"vt {a:.6f} {b:.6f}" for a, b in uv)
    f = "\n".join(f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in mesh.faces)
    return v + "\n" + vt + "\n" + f + "\n"


def _quat_yaw(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def _configure_visual(
    spec: mujoco.MjSpec, cfg: BundleConfig, extent: float, centre: np.ndarray
) -> None:
    spec.stat.extent = extent
    spec.stat.center = centre
    spec.visual.map.znear = cfg.znear_m / extent
    spec.visual.map.zfar = cfg.zfar_m / extent
    spec.visual.quality.shadowsize = 4096 if cfg.shadows else 0
    spec.visual.quality.offsamples = cfg.msaa_samples
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    for k in range(cfg.extra_lights):
        light = spec.worldbody.add_light(name=f"sun{k}")
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.dir = [0.3 * (-1) ** k, 0.4, -1.0]
        light.pos = [centre[0], centre[1], 5.0]
        light.diffuse = [0.35, 0.35, 0.35]
        light.castshadow = cfg.shadows


def build_spec(
    scene: SceneDescription, cfg: BundleConfig, assets: Path
) -> tuple[mujoco.MjSpec, list[dict]]:
    """The MjSpec of ``scene`` with mesh files written into ``assets``; and the geom table."""
    spec = mujoco.MjSpec()
    spec.modelname = scene.name
    spec.compiler.degree = False
    spec.meshdir = str(assets)
    lo = np.min([o.aabb[0] for o in scene.objects], axis=0)
    hi = np.max([o.aabb[1] for o in scene.objects], axis=0)
    _configure_visual(spec, cfg, float(np.linalg.norm(hi - lo)) or 1.0, (lo + hi) / 2)
    _add_atlas(spec, assets)
    for name in sorted(
        {m for o in scene.objects for m in o.model.visuals if not atlas.is_opaque(m)}
    ):
        spec.add_material(name=name, rgba=list(PALETTE[name]))
    geoms: list[dict] = []
    for obj in scene.objects:
        _add_object(spec, obj, assets, geoms)
    if scene.fence is not None:
        _add_fence(spec, scene.fence)
    return spec, geoms


FENCE_HEIGHT_M, FENCE_THICKNESS_M = 1.5, 0.2


def _add_fence(spec: mujoco.MjSpec, rect: tuple[float, float, float, float]) -> None:
    """Four collision-only boxes just outside ``rect`` (never rendered, in no grid: the
    navigation grid already ends at the floor's edge)."""
    x0, y0, x1, y1 = rect
    t, h = FENCE_THICKNESS_M, FENCE_HEIGHT_M
    cx, cy, sx, sy = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2 + t, (y1 - y0) / 2 + t
    sides = [
        ((cx, y0 - t / 2), (sx, t / 2)),
        ((cx, y1 + t / 2), (sx, t / 2)),
        ((x0 - t / 2, cy), (t / 2, sy)),
        ((x1 + t / 2, cy), (t / 2, sy)),
    ]
    for k, ((px, py), (hx, hy)) in enumerate(sides):
        spec.worldbody.add_geom(
            name=f"fence{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[hx, hy, h / 2],
            pos=[px, py, h / 2],
            group=COLLISION_GROUP,
            rgba=[0.5, 0.5, 0.5, 0.0],
            contype=1,
            conaffinity=1,
        )


def _add_mesh_file(
    spec: mujoco.MjSpec,
    assets: Path,
    name: str,
    mesh: trimesh.Trimesh,
    shell: bool,
    uv: np.ndarray | None = None,
) -> None:
    (assets / f"{name}.obj").write_text(_obj_text(mesh, uv))
    m = spec.add_mesh(name=name, file=f"{name}.obj")
    if shell:  # merged visual meshes need not be closed
        m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL


def _add_atlas(spec: mujoco.MjSpec, assets: Path) -> None:
    """The colour atlas texture (assets/palette.png) and the one material that uses it."""
    cv2.imwrite(str(assets / "palette.png"), atlas.atlas_image()[..., ::-1])
    spec.texturedir = str(assets)
    spec.add_texture(
        name=atlas.TEXTURE_NAME, type=mujoco.mjtTexture.mjTEXTURE_2D, file="palette.png"
    )
    material = spec.add_material(
        name=atlas.MATERIAL_NAME, rgba=[1.0, 1.0, 1.0, 1.0], specular=0.3, shininess=0.3
    )
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = atlas.TEXTURE_NAME


def _visual_meshes(obj: SceneObject) -> list[tuple[str, trimesh.Trimesh, np.ndarray | None]]:
    """(material, world-frame mesh, texture coordinates): the opaque parts merged into one
    atlas-textured mesh, each transparent material a mesh of its own."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = obj.rotation, obj.pos
    out = []
    merged = atlas.merge_opaque(obj.model.visuals)
    if merged is not None:
        out.append((atlas.MATERIAL_NAME, merged[0], merged[1]))
    out += [
        (m, mesh, None) for m, mesh in sorted(obj.model.visuals.items()) if not atlas.is_opaque(m)
    ]
    for _, mesh, _ in out:
        mesh.apply_transform(T)
    return out


def _add_object(spec: mujoco.MjSpec, obj: SceneObject, assets: Path, geoms: list[dict]) -> None:
    for k, (material, mesh, uv) in enumerate(_visual_meshes(obj)):
        name = f"o{obj.id}_v{k}"
        _add_mesh_file(spec, assets, name, mesh, shell=True, uv=uv)
        spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=name,
            material=material,
            contype=0,
            conaffinity=0,
            group=VISUAL_GROUP,
        )
        geoms.append({"name": name, "object_id": obj.id, "role": "visual"})
    for k, part in enumerate(obj.model.parts):
        name = f"o{obj.id}_c{k}"
        common = dict(
            name=name, group=COLLISION_GROUP, rgba=[0.5, 0.5, 0.5, 0.0], contype=1, conaffinity=1
        )
        if part.kind == "mesh":
            _add_mesh_file(
                spec, assets, name, trimesh.convex.convex_hull(obj.world_hulls[k]), shell=False
            )
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, **common)
        else:
            kind = {
                "box": mujoco.mjtGeom.mjGEOM_BOX,
                "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
                "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            }[part.kind]
            size = (
                part.size / 2
                if part.kind == "box"
                else ([part.size[0], part.size[1] / 2, 0] if part.kind == "cylinder" else part.size)
            )
            spec.worldbody.add_geom(
                type=kind,
                size=list(size),
                pos=list(obj.to_world(part.pos[None])[0]),
                quat=_quat_yaw(obj.yaw),
                **common,
            )
        geoms.append({"name": name, "object_id": obj.id, "role": "collision"})


def _grids(scene: SceneDescription, cfg: BundleConfig) -> dict:
    bounds = scene.bounds or tuple(
        np.concatenate(
            [
                np.min([o.aabb[0, :2] for o in scene.objects], 0),
                np.max([o.aabb[1, :2] for o in scene.objects], 0),
            ]
        )
    )
    floors = scene.floor_rects() or [bounds]
    nav_spec = grid_for_bounds(bounds, cfg.nav_cell_m)
    sem_spec = grid_for_bounds(bounds, cfg.semantic_cell_m)
    solid = [o for o in scene.objects if o.category != "free-space"]
    nav = navigation_grid(solid, floors, nav_spec, cfg.body.radius_m, cfg.body.height_m)
    sem = semantic_grid(scene.objects, floors, sem_spec, cfg.body.height_m)
    targets = [o for o in scene.objects if o.category not in ("structure", "free-space")]
    walls = obstacle_mask(
        [o for o in scene.objects if o.category == "structure"], nav_spec, cfg.body.height_m
    )
    vps = [view_points(o, nav, nav_spec, cfg.body.success_distance_m, walls) for o in targets]
    offsets = np.cumsum([0] + [len(v) for v in vps])
    return {
        "nav": nav,
        "sem": sem,
        "nav_spec": nav_spec,
        "sem_spec": sem_spec,
        "vp_ids": np.array([o.id for o in targets], dtype=np.int32),
        "vp_cells": np.concatenate(vps).astype(np.int32) if vps else np.zeros(0, np.int32),
        "vp_offsets": offsets.astype(np.int64),
    }


def _spec_dict(spec: GridSpec) -> dict:
    return {
        "origin": [float(v) for v in spec.origin],
        "cell_m": spec.cell_m,
        "shape": list(spec.shape),
    }


def write_bundle(
    scene: SceneDescription, out_dir: str | Path, cfg: BundleConfig | None = None
) -> Path:
    """Write ``scene`` as a bundle at ``out_dir``; compile and step it as the check.

    Raises BundleError if ``out_dir`` exists (unless ``cfg.overwrite``) or the MJCF fails to
    compile. Nothing is left at ``out_dir`` unless the whole bundle was written.
    """
    cfg = cfg or BundleConfig()
    out = Path(out_dir).resolve()
    if out.exists() and not cfg.overwrite:
        raise BundleError(f"{out} exists; choose another output folder or set overwrite=true")
    if out.exists() and not (out / "manifest.json").is_file():
        raise BundleError(
            f"{out} exists and is not a scene bundle; overwrite=true replaces bundles only"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        _write_into(scene, tmp, cfg)
        _readable_by_all(tmp)
        old = None
        if out.exists():  # move the old bundle aside first, so a crash loses neither
            old = out.parent / f".{out.name}.old-{os.getpid()}"
            os.replace(out, old)
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _readable_by_all(folder: Path) -> None:
    """Permissions of a folder made by ``mkdtemp`` (0700) as if made by ``mkdir``: what the
    umask allows (usually 0755), so other users and containers can read the bundle."""
    umask = os.umask(0)
    os.umask(umask)
    folder.chmod(0o777 & ~umask)


def _write_into(scene: SceneDescription, tmp: Path, cfg: BundleConfig) -> None:
    t0 = time.perf_counter()
    assets = tmp / "assets"
    assets.mkdir()
    spec, geoms = build_spec(scene, cfg, assets)
    try:
        model = spec.compile()
    except ValueError as e:
        raise BundleError(f"MJCF of scene '{scene.name}' does not compile: {e}") from e
    xml = re.sub(r'meshdir="[^"]*"', 'meshdir="assets"', spec.to_xml(), count=1)  # relocatable
    xml = re.sub(r'texturedir="[^"]*"', 'texturedir="assets"', xml, count=1)
    (tmp / "scene.xml").write_text(xml)
    compile_s = time.perf_counter() - t0
    grids = _grids(scene, cfg)
    navigable_m2 = float(grids["nav"].sum()) * grids["nav_spec"].cell_m ** 2
    if navigable_m2 < cfg.min_navigable_m2:
        raise BundleError(
            f"scene '{scene.name}': only {navigable_m2:.2f} m² of floor is navigable (less than "
            f"{cfg.min_navigable_m2:g} m²) for an agent of radius {cfg.body.radius_m} m: the "
            "floor is covered by obstacles lower than the agent's height "
            f"({cfg.body.height_m} m); check up_axis and unit_scale, or that the floor is "
            "recognised as the lowest large horizontal surface"
        )
    np.savez_compressed(
        tmp / "grids.npz",
        navigation=grids["nav"],
        semantic=grids["sem"],
        view_point_object_ids=grids["vp_ids"],
        view_point_cells=grids["vp_cells"],
        view_point_offsets=grids["vp_offsets"],
    )
    manifest = _manifest(scene, cfg, geoms, grids, model)
    manifest["timing_s"] = {"build_and_compile": round(compile_s, 3)}
    (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1))
    _check_loads(tmp)
    from mjnav.scene.preview import write_preview

    write_preview(grids["sem"], tmp / "preview.png")


def _manifest(
    scene: SceneDescription, cfg: BundleConfig, geoms: list[dict], grids: dict, model
) -> dict:
    vp_counts = dict(
        zip(grids["vp_ids"].tolist(), np.diff(grids["vp_offsets"]).tolist(), strict=False)
    )
    objects = []
    for o in scene.objects:
        entry = o.manifest_entry()
        entry["category_id"] = CATEGORY_ID[o.category]
        entry["instance_id"] = o.id
        entry["num_view_points"] = vp_counts.get(o.id, 0)
        objects.append(entry)
    return {
        "format": BUNDLE_FORMAT,
        "name": scene.name,
        "units": {"length": "m", "angle": "rad"},
        "categories": list(CATEGORIES),
        "objects": objects,
        "rooms": scene.rooms,
        "doors": scene.doors,
        "fence": list(scene.fence) if scene.fence is not None else None,
        "geoms": geoms,
        "grids": {
            "navigation": _spec_dict(grids["nav_spec"]),
            "semantic": _spec_dict(grids["sem_spec"]),
            "agent_radius_m": cfg.body.radius_m,
            "body_height_m": cfg.body.height_m,
            "success_distance_m": cfg.body.success_distance_m,
        },
        "stats": {
            "ngeom": int(model.ngeom),
            "nmesh": int(model.nmesh),
            "triangles": int(model.nmeshface),
            "visual_triangles": _visual_triangles(model),
        },
        "bundle_config": asdict(cfg),
        "source": scene.source,
        "versions": {"mujoco": mujoco.__version__, "bundle_format": BUNDLE_FORMAT},
    }


def _visual_triangles(model) -> int:
    total = 0
    for g in range(model.ngeom):
        if model.geom_group[g] == VISUAL_GROUP and model.geom_dataid[g] >= 0:
            total += int(model.mesh_facenum[model.geom_dataid[g]])
    return total


def _check_loads(folder: Path) -> None:
    try:
        model = mujoco.MjModel.from_xml_path(str(folder / "scene.xml"))
    except ValueError as e:
        raise BundleError(f"the written scene.xml does not load: {e}") from e
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data)


def content_hash(folder: str | Path) -> str:
    """SHA-256 over the bundle's files (names and bytes), excluding timing fields."""
    folder = Path(folder)
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        data = path.read_bytes()
        if path.suffix == ".npz":  # zip members carry timestamps: hash the arrays instead
            with np.load(path) as arrays:
                data = b"".join(k.encode() + arrays[k].tobytes() for k in sorted(arrays.files))
        elif path.name == "manifest.json":
            manifest = json.loads(data)
            manifest.pop("timing_s", None)
            data = json.dumps(manifest, sort_keys=True).encode()
        h.update(str(path.relative_to(folder)).encode())
        h.update(data)
    return h.hexdigest()
