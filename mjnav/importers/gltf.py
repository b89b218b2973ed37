"""A glTF/GLB scene whose nodes are objects → one object per node, categories from the node
names (or ``categories=``). The file's x, y are kept and z shifted so the lowest object stands at
z = 0; every object's rotation is baked into its model (yaw 0)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import trimesh

from mjnav.errors import MeshImportError
from mjnav.importers.core import (
    check_output,
    check_upright,
    group_category,
    load_mapping,
    mesh_to_model,
    warn_unknown,
    write_imported,
)
from mjnav.importers.mesh_io import (
    GLTF_SUFFIXES,
    MeshNode,
    check_scale,
    clean_mesh,
    count_mesh_nodes,
    load_nodes,
)
from mjnav.scene.bundle import BundleConfig
from mjnav.scene.decompose import (
    CoacdConfig,
)
from mjnav.scene.objects import SceneObject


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
    items = _categorised(path, groups, extra, up_axis)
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
    return write_imported(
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


def _categorised(path: Path, groups: dict, extra: dict, up_axis: str) -> list[tuple]:
    """(node, category, cleaned mesh) of each top-level node: its name's category, a floor slab
    with no name as ``free-space``, the rest ``other`` (one warning lists them)."""
    items, unknown = [], []
    for group, members in groups.items():
        mesh = trimesh.util.concatenate([m.mesh for m in members])
        category = group_category(group, members, extra)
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
    warn_unknown(path, unknown, "node")
    return items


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


MODE = "scene"


def detect(path: Path, cfg) -> bool:
    """A glTF / GLB file with more than one mesh node."""
    return path.suffix.lower() in GLTF_SUFFIXES and path.is_file() and count_mesh_nodes(path) > 1


def convert(cfg, bundle_cfg: BundleConfig) -> Path:
    return import_gltf_scene(
        cfg.input,
        cfg.output,
        cfg.categories,
        unit_scale=cfg.unit_scale,
        up_axis=cfg.up_axis,
        coacd_cfg=cfg.coacd,
        bundle_cfg=bundle_cfg,
    )
