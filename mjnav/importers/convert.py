"""The converter (``tools/convert.py``): which format an input is, and the one call that
converts a file — or every file of a folder, resumably — into bundles.

Each input format is a module of :mod:`mjnav.importers` with ``MODE`` (its ``mode=`` name),
``detect(path, cfg)`` (whether an input in ``mode=auto`` is of that format) and
``convert(cfg, bundle_cfg)``; :data:`FORMATS` lists them in the order ``auto`` asks them, so
adding a format is adding a module and its entry there.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path

from mjnav.errors import ConfigError, MjnavError
from mjnav.files import OutputLock
from mjnav.importers import gltf, habitat, mesh, mjcf, procthor, room
from mjnav.importers.core import checked_category, import_bundle_config, import_coacd_config
from mjnav.importers.mesh_io import SUPPORTED_SUFFIXES, check_unit_scale, up_axis_matrix
from mjnav.importers.mjcf import check_collision_mode
from mjnav.scene.bundle import BundleConfig
from mjnav.scene.decompose import CoacdConfig

# the order mode=auto asks the formats in: the house datasets by their content or name, then a
# category given (one object), MJCF, a multi-node glTF scene, a scan by its name; a mesh last
FORMATS = (procthor, habitat, mesh, mjcf, gltf, room)
MODES = ("auto", *(f.MODE for f in FORMATS))
SINGLE_OBJECT = (mesh.MODE,)  # the modes ``category=`` applies to
USAGE = "python tools/convert.py input=<file> output=<bundle dir> [category=…] [unit_scale=…]"


@dataclass
class ConvertConfig:
    """Schema of ``conf/convert.yaml``: which file to convert, how, and where to."""

    input: str = "???"  # a file (or a folder of them) of any format of mjnav.importers
    output: str = "???"  # bundle folder to create (a folder input: one bundle per file in it)
    category: str | None = None  # mesh mode: None → from the file name
    unit_scale: float = 1.0  # metres per file unit (0.001 for mm, 0.01 for cm)
    up_axis: str = "z"  # "y" for glTF's convention, "z" for MuJoCo's
    mode: str = "auto"  # auto | mesh | scene | room | mjcf | procthor | habitat
    # scene / mjcf / procthor / habitat: a JSON file {name: category} (named categories=, as
    # mapping= would select the conf/mapping config group under Hydra)
    categories: str | None = None
    collision: str = "keep"  # mjcf mode: keep the model's collision geoms, or decompose
    overwrite: bool = False
    coacd: CoacdConfig = field(default_factory=import_coacd_config)
    # procthor mode (a house JSON): AI2's procthor/databases/asset-database.json
    asset_db: str = ""
    children: bool = False  # procthor mode: also the objects on receptacles
    # habitat mode, a *.scene_dataset_config.json: which of its scene instances (its name, as
    # in <name>.scene_instance.json; empty: the dataset's only one)
    scene: str = ""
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
    """``cfg.mode``, or for ``auto`` the first of :data:`FORMATS` whose ``detect`` takes the
    input (a ProcTHOR house or a Habitat dataset by its content or name; ``category=`` given →
    mesh; an .xml file → mjcf; a glTF with more than one mesh node → scene; a name with "room"
    or "scan" → room; otherwise mesh). ConfigError for a JSON file of no known format, and when
    ``category=`` is given with a mode that has no single object to give it to."""
    path = Path(cfg.input)
    if cfg.category and cfg.mode not in ("auto", *SINGLE_OBJECT):
        raise ConfigError(
            f"category={cfg.category} names the one object of mode=mesh, but mode={cfg.mode} "
            + (
                "makes a room scan (structure)"
                if cfg.mode == room.MODE
                else "makes one object per node: pass categories=<json {node name: category}> instead"
            )
        )
    if cfg.mode != "auto":
        return cfg.mode
    for fmt in FORMATS:
        if fmt.detect(path, cfg):
            return fmt.MODE
    if path.suffix.lower() != ".json":
        return mesh.MODE
    raise ConfigError(
        f"input={path}: a JSON file that is neither a ProcTHOR house (rooms with floorPolygon, "
        "walls) nor a Habitat *.scene_dataset_config.json / *.scene_instance.json; the "
        "converter reads those, meshes, glTF scenes, MJCF and room scans"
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


FOLDER_SUFFIXES = (".json", *SUPPORTED_SUFFIXES, ".xml")  # what a folder input converts


def bundle_name(path: Path) -> str:
    """The bundle a file of a folder input becomes: its name without its format's suffix
    (``kitchen.scene_instance.json`` → ``kitchen``, ``chair.glb`` → ``chair``)."""
    name = path.name
    for suffix in (habitat.SCENE_SUFFIX, habitat.DATASET_SUFFIX):
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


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
        dest = out / bundle_name(path)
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
    fmt = next(f for f in FORMATS if f.MODE == mode)
    return fmt.convert(cfg, bundle_cfg)


def summary(bundle_dir: str | Path) -> str:
    """One line about a bundle: objects, categories, collision parts."""
    manifest = json.loads((Path(bundle_dir) / "manifest.json").read_text())
    objects = manifest["objects"]
    counts = Counter(o["category"] for o in objects)
    cats = ", ".join(f"{c}×{n}" for c, n in sorted(counts.items()))
    parts = sum(o["num_parts"] for o in objects)
    mode = manifest["source"].get("mode")
    return f"{len(objects)} objects ({cats}), {parts} collision parts, mode {mode}"
