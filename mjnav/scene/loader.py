"""Reading scene bundles back: the compiled model, its manifest, grids and geom → object tables."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from mjnav.categories import CATEGORY_ID, VOID
from mjnav.errors import BundleError
from mjnav.scene.bundle import BUNDLE_FORMAT
from mjnav.scene.grids import GridSpec

REQUIRED_FILES = ("scene.xml", "manifest.json", "grids.npz")


def _grid_spec(d: dict) -> GridSpec:
    return GridSpec(np.array(d["origin"], float), float(d["cell_m"]), tuple(d["shape"]))


@dataclass
class SceneBundle:
    """A scene bundle on disk. ``model`` compiles on first use."""

    path: Path
    manifest: dict
    navigation: np.ndarray  # (R, C) bool
    semantic: np.ndarray  # (R', C') uint8
    nav_spec: GridSpec
    sem_spec: GridSpec
    view_point_object_ids: np.ndarray
    view_point_cells: np.ndarray
    view_point_offsets: np.ndarray

    @cached_property
    def model(self) -> mujoco.MjModel:
        try:
            return mujoco.MjModel.from_xml_path(str(self.path / "scene.xml"))
        except ValueError as e:
            raise BundleError(
                f"{self.path / 'scene.xml'} does not compile: {e}; regenerate the bundle"
            ) from e

    @cached_property
    def objects(self) -> dict[int, dict]:
        return {o["id"]: o for o in self.manifest["objects"]}

    @cached_property
    def geom_object_id(self) -> np.ndarray:
        """(ngeom,) int32: object id of each geom of ``model`` (0 for geoms of no object)."""
        table = np.zeros(self.model.ngeom, dtype=np.int32)
        for g in self.manifest["geoms"]:
            gid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, g["name"])
            if gid < 0:
                raise BundleError(f"{self.path}: manifest geom '{g['name']}' is not in scene.xml")
            table[gid] = g["object_id"]
        return table

    @cached_property
    def object_category_id(self) -> np.ndarray:
        """(max object id + 1,) category id of each object id (void for 0)."""
        table = np.full(max(self.objects) + 1, VOID, dtype=np.uint8)
        for oid, o in self.objects.items():
            table[oid] = CATEGORY_ID[o["category"]]
        return table

    @cached_property
    def geom_category_id(self) -> np.ndarray:
        """(ngeom,) uint8 category id of each geom."""
        return self.object_category_id[self.geom_object_id]

    def view_point_cells_of(self, object_id: int) -> np.ndarray:
        """Flat indices into ``navigation`` of an object's view points (empty if it has none)."""
        idx = np.searchsorted(self.view_point_object_ids, object_id)
        if idx >= len(self.view_point_object_ids) or self.view_point_object_ids[idx] != object_id:
            return np.zeros(0, dtype=self.view_point_cells.dtype)
        return self.view_point_cells[
            self.view_point_offsets[idx] : self.view_point_offsets[idx + 1]
        ]

    def view_points(self, object_id: int) -> np.ndarray:
        """(K, 2) world x, y of the view points of an object (navigable cells within the
        success distance of its footprint)."""
        cells = self.view_point_cells_of(object_id)
        if not len(cells):
            return np.zeros((0, 2))
        rc = np.stack(np.unravel_index(cells, self.nav_spec.shape), -1)
        return self.nav_spec.to_world(rc)


def load_bundle(path: str | Path) -> SceneBundle:
    """Open the bundle folder ``path``; raises BundleError naming what is missing or corrupt."""
    path = Path(path)
    if not path.is_dir():
        raise BundleError(
            f"scene bundle {path} does not exist; generate it with tools/generate_houses.py or tools/convert.py"
        )
    missing = [f for f in REQUIRED_FILES if not (path / f).exists()]
    if missing:
        raise BundleError(
            f"scene bundle {path} lacks {', '.join(missing)}; it is incomplete, regenerate it"
        )
    try:
        manifest = json.loads((path / "manifest.json").read_text())
        grids = np.load(path / "grids.npz")
        arrays = {k: grids[k] for k in grids.files}
    except (ValueError, OSError, KeyError) as e:
        raise BundleError(f"scene bundle {path} is corrupt ({e}); regenerate it") from e
    if manifest.get("format") != BUNDLE_FORMAT:
        raise BundleError(
            f"{path}/manifest.json has format {manifest.get('format')}, expected {BUNDLE_FORMAT}; regenerate it"
        )
    order = np.argsort(arrays["view_point_object_ids"], kind="stable")
    ids = arrays["view_point_object_ids"]
    if not np.all(order == np.arange(len(ids))):
        raise BundleError(f"{path}/grids.npz: view point table is not sorted by object id")
    return SceneBundle(
        path,
        manifest,
        arrays["navigation"].astype(bool),
        arrays["semantic"],
        _grid_spec(manifest["grids"]["navigation"]),
        _grid_spec(manifest["grids"]["semantic"]),
        ids,
        arrays["view_point_cells"],
        arrays["view_point_offsets"],
    )
