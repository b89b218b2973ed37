"""Habitat scene datasets (HSSD, ReplicaCAD and others) → mjnav bundles.

    python tools/convert.py input=<dataset>.scene_dataset_config.json scene=<name> output=…
    python tools/convert.py input=<scene>.scene_instance.json output=…   # its dataset found above

A dataset config names where its stage and object configs are (``paths``: folders and globs of
``*.stage_config.json`` / ``*.object_config.json``, or ``.glb`` files that are templates of
their own), derived templates (``configs``: an ``original_file`` with ``attributes``
overrides, or ``attributes`` alone, on top of ``default_attributes``) and its scene instances.
A scene instance places one stage and object instances by template name. Resolution follows
habitat-sim's (``AbstractAttributesManager.getFullAttrNameFromStr``): a handle equal to the
name, else the first handle (sorted) that contains it, case-insensitively; a config's
``render_asset`` is relative to the config's folder (a derived template without an original
file: the dataset's folder).

Placement, as habitat-sim places a rigid object: the asset's vertices are turned by the
config's frame (``up`` → +Y, ``front`` → −Z), scaled by ``scale`` × the instance's
``uniform_scale`` × ``non_uniform_scale``, rotated by the instance's ``rotation`` (quaternion
w, x, y, z) and moved by its ``translation``; with ``translation_origin`` ``com`` (the instance's
value, else the scene's, else ``com``) the translation is where the object's centre of mass goes —
the config's ``COM`` (scaled), else the centre of the placed mesh's bounding box — and
``asset_local`` puts the asset's own origin there. The stage lies at the world origin with its
scale and frame (habitat-sim ignores a stage instance's translation and rotation; so does this).
Habitat is Y-up, −Z forward and right-handed: mjnav's (x, y, z) is Habitat's (x, −z, y).

The stage becomes the room (:func:`mjnav.importers.room.room_structure`: its floor moved to z = 0,
the walls and furniture of the stage mesh as collision boxes over a height band, the floor
fenced); every object instance becomes an object, its template converted once per (template,
scale) and turned for each instance. Categories: ``categories=`` entries (by template name) first,
then the template's ``semantic_id`` in the dataset's lexicon (a semantic descriptor JSON with
``classes: [{id, name}]``, as HSSD and ReplicaCAD ship), then the template's name; unmatched →
``other``, reported. Articulated objects (doors, cabinets with joints) are not imported: they are
listed in a warning.
"""

from __future__ import annotations

import glob
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from mjnav.categories import resolve_category
from mjnav.errors import ConfigError, MeshImportError
from mjnav.importers.core import (
    check_output,
    load_mapping,
    mesh_to_model,
    read_json_input,
    rotated_model,
    warn_unknown,
    write_imported,
)
from mjnav.importers.mesh_io import load_mesh
from mjnav.importers.room import room_structure
from mjnav.scene.bundle import BundleConfig
from mjnav.scene.decompose import CoacdConfig
from mjnav.scene.objects import SceneObject

MODE = "habitat"
DATASET_SUFFIX = ".scene_dataset_config.json"
SCENE_SUFFIX = ".scene_instance.json"
KINDS = {"stage": ("stages", ".stage_config.json"), "object": ("objects", ".object_config.json")}
# Habitat (x, y, z), Y-up and −Z forward, → mjnav (x, −z, y), Z-up and +Y forward
HABITAT_TO_MJNAV = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
TRANSLATION_ORIGINS = ("com", "asset_local")


@dataclass
class Template:
    """A stage or object template: its handle, attributes and the folder its assets are in."""

    handle: str
    attrs: dict
    folder: Path

    @property
    def name(self) -> str:
        """The handle's simple name (``objects/chair.object_config.json`` → ``chair``)."""
        base = self.handle.rsplit("/", 1)[-1]
        for suffix in (*(s for _, s in KINDS.values()), ".glb", ".gltf"):
            if base.endswith(suffix):
                return base[: -len(suffix)]
        return base

    def asset(self) -> Path:
        value = self.attrs.get("render_asset")
        if not value:
            raise ConfigError(f"template '{self.handle}' names no render_asset")
        path = Path(value)
        return path if path.is_absolute() else self.folder / path

    def frame(self) -> np.ndarray:
        """(3, 3) the config's frame turned to Habitat's: ``up`` → +Y, ``front`` → −Z."""
        up = np.asarray(self.attrs.get("up", [0, 1, 0]), float)
        front = np.asarray(self.attrs.get("front", [0, 0, -1]), float)
        if np.linalg.norm(up) == 0 or np.linalg.norm(front) == 0 or abs(up @ front) > 1e-6:
            return np.eye(3)  # habitat-sim falls back to the default frame
        up, back = up / np.linalg.norm(up), -front / np.linalg.norm(front)
        return np.stack([np.cross(up, back), up, back])

    def scale(self) -> np.ndarray:
        return np.asarray(self.attrs.get("scale", [1, 1, 1]), float)


def quaternion_matrix(q: list[float]) -> np.ndarray:
    """(3, 3) rotation of a quaternion given as [w, x, y, z] (Habitat's order)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class Dataset:
    """A Habitat scene dataset config's templates, scene instances and lexicon."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.folder = self.path.parent
        data = read_json_input(self.path)
        if not isinstance(data, dict):
            raise ConfigError(f"{self.path}: not a scene dataset config (a JSON object)")
        self.templates = {
            kind: self._templates(data.get(key, {}), suffix, kind)
            for kind, (key, suffix) in KINDS.items()
        }
        self.scenes = {
            p.name[: -len(SCENE_SUFFIX)]: p
            for p in self._files(data.get("scene_instances", {}).get("paths", {}), SCENE_SUFFIX)
        }
        self.lexicon = self._lexicon(data)

    def _files(self, paths: dict, suffix: str, ext: str = ".json") -> list[Path]:
        """The files a ``paths`` entry lists: folders (their files ending in ``suffix``) and
        globs, relative to the dataset's folder, in sorted order."""
        out: list[Path] = []
        for entry in paths.get(ext, []):
            wanted = suffix if ext == ".json" else ext  # a config, or an asset of that type
            for hit in sorted(glob.glob(str(self.folder / entry))):
                p = Path(hit)
                if p.is_dir():
                    out += sorted(f for f in p.iterdir() if f.name.lower().endswith(wanted))
                elif p.name.lower().endswith(wanted):
                    out.append(p)
        return out

    def _handle(self, path: Path) -> str:
        try:
            return path.relative_to(self.folder).as_posix()
        except ValueError:
            return path.as_posix()

    def _templates(self, section: dict, suffix: str, kind: str) -> dict[str, Template]:
        defaults = dict(section.get("default_attributes", {}))
        out: dict[str, Template] = {}
        paths = section.get("paths", {})
        for f in self._files(paths, suffix):
            out[self._handle(f)] = Template(self._handle(f), defaults | _read(f), f.parent)
        for ext in (e for e in paths if e != ".json"):  # asset files as templates of their own
            for f in self._files(paths, suffix, ext):
                config = f.with_name(f.name[: -len(f.suffix)] + suffix)
                if config.is_file():
                    out[self._handle(config)] = Template(
                        self._handle(config), defaults | _read(config), f.parent
                    )
                else:
                    attrs = defaults | {"render_asset": f.name}
                    if kind == "stage" and not defaults:  # habitat-sim's frame for a bare stage
                        attrs |= {"up": [0, 0, 1], "front": [0, 1, 0]}  # asset (MP3D's)
                    out[self._handle(f)] = Template(self._handle(f), attrs, f.parent)
        for entry in section.get("configs", []):
            attrs = entry.get("attributes", {})
            if entry.get("original_file"):
                base = _lookup(out, entry["original_file"], f"{kind} config", self.path)
                handle = entry.get("template_handle") or base.handle
                out[handle] = Template(handle, base.attrs | attrs, base.folder)
            elif entry.get("template_handle"):
                handle = entry["template_handle"]
                out[handle] = Template(handle, defaults | attrs, self.folder)
        return out

    def _lexicon(self, data: dict) -> dict[int, str]:
        """semantic id → class name from the dataset's semantic descriptors (``classes``)."""
        section = data.get("semantic_scene_descriptor_instances", {})
        files = self._files(section.get("paths", {}), ".json")
        files += [
            self.folder / v for k, v in section.items() if k != "paths" and isinstance(v, str)
        ]
        lexicon: dict[int, str] = {}
        for f in files:
            try:
                content = json.loads(f.read_text())
            except (OSError, json.JSONDecodeError):
                continue
            if isinstance(content, dict) and isinstance(content.get("classes"), list):
                for c in content["classes"]:
                    if isinstance(c, dict) and "id" in c and "name" in c:
                        lexicon[int(c["id"])] = str(c["name"])
        return lexicon

    def template(self, kind: str, name: str) -> Template:
        return _lookup(self.templates[kind], name, f"{kind} template", self.path)

    def scene(self, name: str) -> Path:
        if not self.scenes:
            raise ConfigError(f"{self.path}: its scene_instances list no *{SCENE_SUFFIX} file")
        if not name:
            if len(self.scenes) == 1:
                return next(iter(self.scenes.values()))
            raise ConfigError(
                f"{self.path} holds {len(self.scenes)} scenes: pick one with scene=<name> "
                f"({', '.join(sorted(self.scenes))})"
            )
        if name not in self.scenes:
            raise ConfigError(
                f"scene={name}: not a scene of {self.path}; its scenes: "
                f"{', '.join(sorted(self.scenes))}"
            )
        return self.scenes[name]


def _read(path: Path) -> dict:
    data = read_json_input(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a template config must be a JSON object")
    return data


def _lookup(templates: dict[str, Template], name: str, what: str, source: Path) -> Template:
    """habitat-sim's resolution: the exact handle, else the first sorted handle containing
    ``name`` (case-insensitive); ConfigError naming the known handles when none does."""
    if name in templates:
        return templates[name]
    hits = sorted(h for h in templates if name.lower() in h.lower())
    if hits:
        return templates[hits[0]]
    known = ", ".join(sorted(templates)[:12]) + (" …" if len(templates) > 12 else "")
    raise ConfigError(f"{source}: no {what} matches '{name}' (known: {known or 'none'})")


def find_dataset(scene_path: Path) -> Path:
    """The dataset config a scene instance file belongs to: the first
    ``*.scene_dataset_config.json`` in its folder or up to three folders above."""
    for folder in [scene_path.parent, *list(scene_path.parents)[1:4]]:
        found = sorted(folder.glob(f"*{DATASET_SUFFIX}"))
        if found:
            return found[0]
    raise ConfigError(
        f"{scene_path}: no *{DATASET_SUFFIX} in its folder or the three above it; give the "
        f"dataset config as input= and the scene as scene={scene_path.name[: -len(SCENE_SUFFIX)]}"
    )


def _placed_mesh(template: Template, scale: np.ndarray, stage: bool = False) -> trimesh.Trimesh:
    """The template's render asset turned by its frame and scaled, in Habitat's axes (a stage's
    open surface is not warned about: no CoACD runs on it)."""
    path = template.asset()
    if not path.is_file():
        raise MeshImportError(f"template '{template.handle}': render asset {path} does not exist")
    mesh = load_mesh(path, 1.0, "z", frame_given=True, warn_open=not stage)  # turned here
    mesh.apply_transform(_affine(np.diag(scale) @ template.frame()))
    return mesh


def _affine(linear: np.ndarray, shift: np.ndarray | None = None) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = linear
    if shift is not None:
        m[:3, 3] = shift
    return m


def _category(template: Template, dataset: Dataset, mapping: dict[str, str]) -> str | None:
    for key in (template.name, template.handle):
        if key in mapping:
            return mapping[key]
    label = dataset.lexicon.get(int(template.attrs.get("semantic_id", 0) or 0))
    for candidate in (label, template.name):
        category = resolve_category(candidate, mapping) if candidate else None
        if category is not None:
            return category
    return None


def _origin(instance: dict, scene: dict, template: Template, mesh: trimesh.Trimesh, scale):
    """Where the asset's origin goes (Habitat axes) and the instance's rotation."""
    rot = quaternion_matrix(instance.get("rotation", [1, 0, 0, 0]))
    translation = np.asarray(instance.get("translation", [0, 0, 0]), float)
    mode = str(
        instance.get("translation_origin") or scene.get("translation_origin") or "com"
    ).lower()
    if mode not in (*TRANSLATION_ORIGINS, "default"):
        raise ConfigError(
            f"translation_origin='{mode}' of '{instance.get('template_name')}': use "
            f"{' or '.join(TRANSLATION_ORIGINS)}"
        )
    if mode == "asset_local":
        return translation, rot
    com = template.attrs.get("COM")
    centre = scale * np.asarray(com, float) if com is not None else mesh.bounds.mean(0)
    return translation - rot @ centre, rot


def import_habitat(
    path: str | Path,
    output: str | Path,
    scene: str = "",
    mapping_file: str | Path | None = None,
    coacd_cfg: CoacdConfig | None = None,
    bundle_cfg: BundleConfig | None = None,
) -> Path:
    """A Habitat scene (the dataset config and ``scene``'s name, or a scene instance file) →
    the bundle ``output`` (see the module docstring)."""
    path = Path(path)
    check_output(output, bundle_cfg)
    if path.name.endswith(SCENE_SUFFIX):
        dataset, scene_path = Dataset(find_dataset(path)), path
    else:
        dataset = Dataset(path)
        scene_path = dataset.scene(scene)
    instance = _read(scene_path)
    mapping = load_mapping(mapping_file)
    stage, room, rect = _stage_room(dataset, instance, scene_path)
    shift = np.array([0.0, 0.0, room.model.info["floor_shift_m"]])
    objects, unknown, models = [room], [], {}
    for k, entry in enumerate(instance.get("object_instances", []), start=2):
        template = dataset.template("object", str(entry.get("template_name", "")))
        category = _category(template, dataset, mapping)
        if category is None:
            unknown.append(template.name)
            category = "other"
        # (the room's floor moved to z = 0 by ``shift``: the objects with it)
        objects.append(
            _instance_object(k, entry, instance, template, category, models, coacd_cfg, shift)
        )
    warn_unknown(scene_path, sorted(set(unknown)), "template")
    _warn_articulated(scene_path, instance)
    return write_imported(
        scene_path,
        MODE,
        objects,
        output,
        bundle_cfg,
        rect=rect,
        dataset=dataset.path.name,
        scene=scene_path.name[: -len(SCENE_SUFFIX)],
        stage=stage.handle,
        floor_shift_m=float(shift[2]),
        mapping=str(mapping_file) if mapping_file else None,
    )


def _warn_articulated(scene_path: Path, instance: dict) -> None:
    """One warning listing the scene's articulated objects, which are not imported."""
    articulated = [e.get("template_name") for e in instance.get("articulated_object_instances", [])]
    if articulated:
        warnings.warn(
            f"{scene_path.name}: {len(articulated)} articulated objects not imported "
            f"(mjnav places rigid objects only): {', '.join(map(str, articulated))}",
            stacklevel=3,
        )


def _stage_room(dataset: Dataset, instance: dict, scene_path: Path):
    """The scene's stage template, the room made of it (the stage at the world origin with its
    scale and frame, in mjnav's axes) and the room's floor rectangle."""
    stage_entry = instance.get("stage_instance") or {}
    if not stage_entry.get("template_name"):
        raise ConfigError(f"{scene_path}: no stage_instance.template_name (the room to import)")
    stage = dataset.template("stage", stage_entry["template_name"])
    room_mesh = _placed_mesh(stage, stage.scale() * _instance_scale(stage_entry), stage=True)
    room_mesh.apply_transform(_affine(HABITAT_TO_MJNAV))
    room, rect = room_structure(room_mesh, stage.handle)
    return stage, room, rect


def _instance_object(
    k, entry, scene, template, category, models, coacd_cfg, shift: np.ndarray
) -> SceneObject:
    """Object ``k`` of one object instance: its template converted once per scale and
    category (``models`` caches it), turned and placed as habitat-sim places it."""
    scale = template.scale() * _instance_scale(entry)
    key = (template.handle, tuple(np.round(scale, 6)), category)
    if key not in models:
        mesh = _placed_mesh(template, scale)
        local = mesh.copy()
        local.apply_transform(_affine(HABITAT_TO_MJNAV))
        models[key] = (mesh, mesh_to_model(local, category, coacd_cfg, template.name))
    mesh, model = models[key]
    origin, rot = _origin(entry, scene, template, mesh, scale)
    turn = HABITAT_TO_MJNAV @ rot @ HABITAT_TO_MJNAV.T  # the instance's rotation, mjnav's axes
    turned, anchor = rotated_model(model, turn)
    # a vertex v of the converted model (at v + its anchor in the template's frame) lands at
    # origin + turn · (v + anchor): the turned model's anchor added on top
    at = HABITAT_TO_MJNAV @ origin + shift
    position = at + turn @ np.asarray(model.info["anchor"], float) + anchor
    info = {
        "template": template.handle,
        "translation": [float(v) for v in entry.get("translation", [0, 0, 0])],
        "rotation": [float(v) for v in entry.get("rotation", [1, 0, 0, 0])],
        "asset_origin": [round(float(v), 6) for v in at],
    }
    return SceneObject(k, category, turned, position, room_id=0, info=info)


def _instance_scale(entry: dict) -> np.ndarray:
    return float(entry.get("uniform_scale", 1.0)) * np.asarray(
        entry.get("non_uniform_scale", [1, 1, 1]), float
    )


def detect(path: Path, cfg) -> bool:
    """A ``*.scene_dataset_config.json`` or ``*.scene_instance.json`` file."""
    name = path.name.lower()
    return name.endswith(DATASET_SUFFIX) or name.endswith(SCENE_SUFFIX)


def convert(cfg, bundle_cfg: BundleConfig) -> Path:
    return import_habitat(
        cfg.input,
        cfg.output,
        scene=cfg.scene,
        mapping_file=cfg.categories,
        coacd_cfg=cfg.coacd,
        bundle_cfg=bundle_cfg,
    )
