"""One mesh file (OBJ, GLB/glTF, STL, PLY) → one object standing on a floor slab."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjnav.categories import (
    resolve_category_or_other,
)
from mjnav.importers.core import (
    check_output,
    check_upright,
    checked_category,
    mesh_to_model,
    write_imported,
)
from mjnav.importers.mesh_io import (
    load_mesh,
)
from mjnav.scene.bundle import BundleConfig
from mjnav.scene.decompose import (
    CoacdConfig,
)
from mjnav.scene.objects import SceneObject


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
    return write_imported(path, "mesh", [obj], output, bundle_cfg, **common)


MODE = "mesh"


def detect(path: Path, cfg) -> bool:
    """``category=`` given: the input is one object of that category, whatever its nodes (a
    mesh is also what any input no other format takes becomes)."""
    return bool(cfg.category)


def convert(cfg, bundle_cfg: BundleConfig) -> Path:
    return import_mesh_file(
        cfg.input,
        cfg.output,
        cfg.category,
        unit_scale=cfg.unit_scale,
        up_axis=cfg.up_axis,
        coacd_cfg=cfg.coacd,
        bundle_cfg=bundle_cfg,
    )
