"""Reading user meshes (OBJ, GLB/glTF, STL, PLY) into MuJoCo's frame, with checks that say the fix.

Frames: MuJoCo is Z-up. glTF is Y-up by specification; with ``up_axis="y"`` a point
(x, y, z) of the file becomes (-x, z, y) in MuJoCo (a rotation: the file's +Y becomes +z and its
+Z, glTF's "front", becomes +y, the front of every mjnav object). Then ``unit_scale`` converts the file's unit
to metres (0.001 for millimetres, 0.01 for centimetres).

Colours: each node's base colour (glTF ``baseColorFactor``, an OBJ material's diffuse colour, or
a PLY's colours) is kept as the mesh's face colours; alpha 0 means "no colour given".
:func:`palette_visuals` maps them onto the nearest material of the palette.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from mjnav.categories import resolve_category
from mjnav.errors import ConfigError, MeshImportError
from mjnav.scene.materials import PALETTE

SUPPORTED_SUFFIXES = (".obj", ".glb", ".gltf", ".stl", ".ply")
GLTF_SUFFIXES = (".glb", ".gltf")
UP_AXES = ("y", "z")
MAX_EXTENT_M = 50.0
MIN_EXTENT_M = 0.02
NO_COLOUR = np.zeros(4, dtype=np.uint8)  # face colour meaning "the file gave none"
# (x, y, z) Y-up → (-x, z, y) Z-up: a proper rotation (det +1) that also turns glTF's forward
# (+Z, where a model's front faces) into mjnav's object front (+y, see mjnav.scene.parts), so an
# imported chair placed with its back to a wall faces into the room.
Y_UP_TO_Z_UP = np.array(
    [[-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)

_STRUCTURE_MATERIALS = ("wall", "floor", "floor_tile", "ceiling", "door_frame")
_OPAQUE = [n for n, c in PALETTE.items() if c[3] >= 0.99 and n not in _STRUCTURE_MATERIALS]
_OPAQUE_RGB = np.array([PALETTE[n][:3] for n in _OPAQUE])


@dataclass
class MeshNode:
    """One geometry node of a file: its name, the node it is grouped under, its world mesh."""

    name: str
    group: str
    mesh: trimesh.Trimesh


def up_axis_matrix(up_axis: str) -> np.ndarray:
    """(4, 4) transform from a file with ``up_axis`` ("y" or "z") to MuJoCo's Z-up frame."""
    if up_axis not in UP_AXES:
        raise ConfigError(f"up_axis='{up_axis}' is not supported; use up_axis=y (glTF) or z")
    return Y_UP_TO_Z_UP.copy() if up_axis == "y" else np.eye(4)


def read_scene(path: str | Path, up_axis: str = "z", *, frame_given: bool = False) -> trimesh.Scene:
    """The file as a trimesh scene; raises MeshImportError for a missing or unreadable file.
    ``frame_given``: the caller turns the file's axes itself from a frame its format names
    (Habitat's ``up`` / ``front``), so a glTF read with ``up_axis="z"`` is not warned about."""
    path = Path(path)
    if not path.is_file():
        raise MeshImportError(
            f"mesh file {path} does not exist; check the path (relative paths start at the "
            f"current folder {Path.cwd()})"
        )
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise MeshImportError(
            f"{path}: '{path.suffix}' files are not supported; export it as one of "
            f"{', '.join(SUPPORTED_SUFFIXES)}"
            + (" (an MJCF model: mode=mjcf or mode=auto)" if path.suffix.lower() == ".xml" else "")
        )
    if path.suffix.lower() in GLTF_SUFFIXES and up_axis == "z" and not frame_given:
        warnings.warn(
            f"{path.name}: glTF files are Y-up by specification, but up_axis='z' was given; "
            "pass up_axis=y unless the file was exported Z-up",
            stacklevel=3,
        )
    with open(path, "rb") as f:
        head = f.read(512)
    kind = sniff_format(head, path.stat().st_size)
    if kind in FOREIGN_FORMATS:
        raise MeshImportError(
            f"{path} is {FOREIGN_FORMATS[kind]}, not a mesh (its first bytes say so); give the "
            f"mesh file itself ({', '.join(SUPPORTED_SUFFIXES)})"
        )
    file_type = kind or path.suffix.lower().lstrip(".")
    if (
        kind
        and f".{kind}" != path.suffix.lower()
        and not (kind == "glb" and path.suffix == ".gltf")
    ):
        warnings.warn(
            f"{path.name}: the content is {kind.upper()}, not what '{path.suffix}' says; read as "
            f"{kind.upper()}",
            stacklevel=3,
        )
    try:
        if file_type == "obj":  # decoded here: trimesh would need charset_normalizer for Latin-1
            text = _decode_text(path.read_bytes())
            scene = trimesh.load(
                io.BytesIO(text.encode("utf-8")),
                file_type="obj",
                force="scene",
                resolver=trimesh.resolvers.FilePathResolver(str(path.parent)),
                process=False,  # trimesh would drop NaN vertices silently: clean_mesh counts them
            )
        else:
            scene = trimesh.load(str(path), file_type=file_type, force="scene", process=False)
    except Exception as e:  # trimesh's loaders raise anything from IndexError to KeyError
        raise MeshImportError(
            f"could not read {path} ({type(e).__name__}: {e}); the file is empty or corrupt: "
            "re-export it"
        ) from None
    return scene


FOREIGN_FORMATS = {
    "png": "a PNG image",
    "jpeg": "a JPEG image",
    "zip": "a ZIP archive (unpack it first)",
    "pdf": "a PDF document",
    "gzip": "a gzip archive (unpack it first)",
    "xml": "an XML file (MJCF models: input=<model>.xml is read by the MJCF importer)",
}


def sniff_format(head: bytes, size: int) -> str | None:
    """The format the first bytes of a file show: glb, ply, stl, gltf, one of
    :data:`FOREIGN_FORMATS`, or None (text: OBJ, or an empty or unknown file)."""
    signatures = {
        b"glTF": "glb",
        b"\x89PNG": "png",
        b"\xff\xd8\xff": "jpeg",
        b"PK\x03\x04": "zip",
        b"%PDF": "pdf",
        b"\x1f\x8b": "gzip",
        b"ply": "ply",
    }
    for magic, kind in signatures.items():
        if head.startswith(magic):
            return kind
    stripped = head.lstrip()
    if stripped.startswith(b"solid") or (
        size >= 84 and size == 84 + 50 * int.from_bytes(head[80:84], "little")
    ):
        return "stl"
    if stripped.startswith(b"{"):
        return "gltf"
    if stripped.startswith(b"<"):
        return "xml"
    return None


def _decode_text(raw: bytes) -> str:
    """A text file's bytes as text: UTF-8 (with or without a BOM), else Latin-1 (which decodes
    any bytes; OBJ keywords and numbers are ASCII, only names and comments differ)."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _node_colour(geom: trimesh.Trimesh) -> np.ndarray:
    """(4,) uint8 base colour of a geometry, or NO_COLOUR."""
    visual = geom.visual
    if visual.kind == "texture":
        material = getattr(visual, "material", None)
        factor = getattr(material, "baseColorFactor", None)
        if factor is None:
            factor = getattr(material, "diffuse", None)
        return NO_COLOUR if factor is None else np.asarray(factor, dtype=np.uint8)[:4]
    if visual.kind in ("face", "vertex"):
        return np.asarray(visual.main_color, dtype=np.uint8)[:4]
    return NO_COLOUR


def _face_colours(geom: trimesh.Trimesh) -> np.ndarray:
    """(F, 4) uint8 colour of each face: the mean of its vertices' colours (a scan's vertex
    colours), the texture sampled at the face's centre (times the base colour), or the node's
    one base colour; NO_COLOUR rows where the file gives none."""
    visual, faces = geom.visual, np.asarray(geom.faces)
    if visual.kind == "vertex":
        colours = np.asarray(visual.vertex_colors, float)[faces].mean(axis=1)
        return np.clip(np.round(colours), 0, 255).astype(np.uint8)
    if visual.kind == "texture":
        uv = getattr(visual, "uv", None)
        material = getattr(visual, "material", None)
        image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
        if uv is not None and image is not None and len(uv) == len(geom.vertices):
            texture = np.asarray(image.convert("RGBA"), float)
            h, w = texture.shape[:2]
            centre = np.asarray(uv, float)[faces].mean(axis=1) % 1.0
            rows = np.clip(((1 - centre[:, 1]) * h).astype(int), 0, h - 1)
            cols = np.clip((centre[:, 0] * w).astype(int), 0, w - 1)
            colours = texture[rows, cols]
            factor = getattr(material, "baseColorFactor", None)
            if factor is not None:
                colours = colours * np.asarray(factor, float)[:4] / 255.0
            return np.clip(np.round(colours), 0, 255).astype(np.uint8)
    return np.tile(_node_colour(geom), (len(faces), 1))


def scene_nodes(scene: trimesh.Scene) -> list[MeshNode]:
    """Every triangle-mesh node of ``scene`` with its node transform applied, in the file's frame.

    ``group`` is the node's object root (see :func:`object_roots`).
    """
    roots = object_roots(scene.graph)
    nodes = []
    for node in scene.graph.nodes_geometry:
        matrix, geom_name = scene.graph.get(node)
        geom = scene.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue  # point clouds and paths carry no surface
        mesh = trimesh.Trimesh(geom.vertices.copy(), geom.faces.copy(), process=False)
        colours = _face_colours(geom)
        mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=colours)
        with np.errstate(invalid="ignore"):  # NaN vertices: counted by clean_mesh
            mesh.merge_vertices()  # UV seams split vertices; without UVs they are one surface
        mesh.apply_transform(matrix)
        nodes.append(MeshNode(str(node), _root_of(scene.graph, node, roots), mesh))
    return nodes


def _children(graph) -> dict[str, list[str]]:
    return {k: list(v) for k, v in graph.transforms.children.items()}


def object_roots(graph) -> list[str]:
    """The nodes that are objects: the base frame's children, looking through wrapper nodes.

    A wrapper ("RootNode", "Scene", "Sketchfab_model") is a lone child with no geometry of its
    own whose name is no category; its children are the objects instead.
    """
    children = _children(graph)
    with_geometry = set(graph.nodes_geometry)
    roots = children.get(graph.base_frame, [])
    while (
        len(roots) == 1
        and roots[0] not in with_geometry
        and children.get(roots[0])
        and resolve_category(roots[0]) is None
    ):
        roots = children[roots[0]]
    return roots


def _root_of(graph, node: str, roots: list[str]) -> str:
    parents = graph.transforms.parents
    current = node
    while current not in roots and current in parents and parents[current] != graph.base_frame:
        current = parents[current]
    return current


def to_mujoco_frame(mesh: trimesh.Trimesh, unit_scale: float, up_axis: str) -> trimesh.Trimesh:
    """``mesh`` rotated to Z-up and scaled by ``unit_scale`` (file unit → m), in place."""
    mesh.apply_transform(up_axis_matrix(up_axis))
    mesh.apply_scale(unit_scale)
    return mesh


def clean_mesh(mesh: trimesh.Trimesh, source: str) -> trimesh.Trimesh:
    """Drop faces on non-finite (NaN / inf) vertices and zero-area faces (each counted in a
    warning) and unused vertices; MeshImportError if none remain."""
    if len(mesh.faces) == 0:
        raise MeshImportError(f"{source} contains no triangles; export the mesh with its faces")
    finite = np.isfinite(mesh.vertices).all(axis=1)
    if not finite.all():
        keep = finite[mesh.faces].all(axis=1)
        if not keep.any():
            raise MeshImportError(f"{source}: every vertex is NaN or infinite; re-export the mesh")
        warnings.warn(
            f"{source}: {int((~finite).sum())} vertices are NaN or infinite; removed the "
            f"{int((~keep).sum())} faces that use them (of {len(keep)})",
            stacklevel=3,
        )
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
    extent = float(np.max(mesh.extents)) if len(mesh.vertices) else 0.0
    good = mesh.area_faces > (1e-7 * max(extent, 1e-9)) ** 2
    if not good.all():
        if not good.any():
            raise MeshImportError(
                f"{source}: all {len(good)} faces have zero area; the mesh is flat or collapsed "
                "(check the export's scale and that it has real geometry)"
            )
        removed = int((~good).sum())
        warnings.warn(f"{source}: removed {removed} zero-area faces of {len(good)}", stacklevel=3)
        mesh.update_faces(good)
    mesh.remove_unreferenced_vertices()
    return mesh


def check_scale(extents: np.ndarray, source: str, unit_scale: float) -> None:
    """Warn when the largest of ``extents`` (m, after ``unit_scale``) is implausible indoors."""
    extent = float(np.max(extents))
    if extent > MAX_EXTENT_M:
        warnings.warn(
            f"{source}: largest extent is {extent:.4g} m with unit_scale={unit_scale:g}; if the "
            "file is in millimetres pass unit_scale=0.001 (centimetres: unit_scale=0.01)",
            stacklevel=3,
        )
    elif extent < MIN_EXTENT_M:
        warnings.warn(
            f"{source}: largest extent is {extent:.4g} m with unit_scale={unit_scale:g}; pass a "
            "larger unit_scale (the file's unit in metres)",
            stacklevel=3,
        )


def check_unit_scale(unit_scale: float) -> None:
    """ConfigError unless ``unit_scale`` (m per file unit) is a positive finite number."""
    if not (np.isfinite(unit_scale) and unit_scale > 0):
        raise ConfigError(
            f"unit_scale={unit_scale} must be > 0: the file's unit in metres (1 for m, 0.01 for "
            "cm, 0.001 for mm)"
        )


def load_nodes(
    path: str | Path, unit_scale: float = 1.0, up_axis: str = "z", *, frame_given: bool = False
) -> list[MeshNode]:
    """The file's mesh nodes in MuJoCo's frame (Z-up, metres); faces not yet checked
    (``frame_given``: see :func:`read_scene`)."""
    up_axis_matrix(up_axis)  # validates up_axis before the file is read
    check_unit_scale(unit_scale)
    scene = read_scene(path, up_axis, frame_given=frame_given)
    nodes = scene_nodes(scene)
    for node in nodes:
        to_mujoco_frame(node.mesh, unit_scale, up_axis)
    return nodes


def load_mesh(
    path: str | Path,
    unit_scale: float = 1.0,
    up_axis: str = "z",
    *,
    warn_open: bool = True,
    frame_given: bool = False,
) -> trimesh.Trimesh:
    """One mesh from an OBJ, GLB/glTF, STL or PLY file, in MuJoCo's frame (Z-up, metres).

    All nodes of a multi-node file are placed by their transforms and concatenated. Raises
    MeshImportError for a missing, unreadable or empty file or one whose faces all have zero area;
    warns about zero-area faces (removed), an implausible size and an open (non-watertight)
    surface (allowed: CoACD pre-processes it; ``warn_open=False`` where no CoACD runs).
    """
    nodes = load_nodes(path, unit_scale, up_axis, frame_given=frame_given)
    if not nodes:
        raise MeshImportError(f"{path} contains no triangle mesh; export the mesh with its faces")
    mesh = trimesh.util.concatenate([n.mesh for n in nodes]) if len(nodes) > 1 else nodes[0].mesh
    mesh = clean_mesh(mesh, str(path))
    check_scale(mesh.extents, str(path), unit_scale)
    if warn_open and not mesh.is_watertight:
        warnings.warn(
            f"{path}: the surface is not closed (not watertight); its pieces' holes are closed "
            "before CoACD, and open sheets are covered by boxes (docs/scenes.md)",
            stacklevel=2,
        )
    return mesh


def count_mesh_nodes(path: str | Path) -> int:
    """How many triangle-mesh nodes a file has (without converting it)."""
    scene = read_scene(path, up_axis="y")
    return sum(
        isinstance(scene.geometry.get(scene.graph.get(n)[1]), trimesh.Trimesh)
        for n in scene.graph.nodes_geometry
    )


def _palette_name(rgba: np.ndarray) -> str:
    """The palette material nearest to an RGBA colour (uint8); translucent → glass."""
    if rgba[3] < 128:
        return "glass"
    d = np.linalg.norm(_OPAQUE_RGB - rgba[:3] / 255.0, axis=1)
    return _OPAQUE[int(np.argmin(d))]


def palette_visuals(mesh: trimesh.Trimesh, default: str) -> dict[str, trimesh.Trimesh]:
    """Split ``mesh`` by face colour into palette materials; uncoloured faces get ``default``."""
    colours = mesh.visual.face_colors if mesh.visual.kind == "face" else None
    if colours is None or np.all(colours == NO_COLOUR):
        return {default: trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)}
    unique, inverse = np.unique(colours, axis=0, return_inverse=True)
    names = [default if np.all(c == NO_COLOUR) else _palette_name(c) for c in unique]
    faces_by_name: dict[str, list[np.ndarray]] = {}
    for k, name in enumerate(names):
        faces_by_name.setdefault(name, []).append(np.flatnonzero(inverse.ravel() == k))
    out = {}
    for name, idx in faces_by_name.items():
        sub = mesh.submesh([np.concatenate(idx)], append=True)
        out[name] = trimesh.Trimesh(sub.vertices, sub.faces, process=False)
    return out
