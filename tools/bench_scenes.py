"""Benchmark scene authoring and single-camera rendering; prints JSON.

    MUJOCO_GL=egl python tools/bench_scenes.py [num_houses=5] [frames=200] [split=val]

    MUJOCO_GL=egl python tools/bench_scenes.py only=kit   # the importer on real furniture only

Reports: the importer on a kit of real third-party meshes (``kit``, default the Kenney kit in
../shared/realdata): conversion time per mesh cold and cached with the importer's settings and
cold with the whole-mesh CoACD settings it replaced, each with its parts and fidelity (Monte-Carlo
symmetric difference against the visual mesh, footprint IoU on the 5 cm navigation grid); time to generate and convert one house with a cold and a warm CoACD cache, CoACD time,
parts and fidelity per mesh template at the default settings, MJCF compile time, geoms and
triangles, rooms and floor area per house for large and small houses, and single-camera fps at 128×128 (depth + segmentation, and RGB) with
``mujoco.Renderer``.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from hydra.core.config_store import ConfigStore  # noqa: E402
from omegaconf import DictConfig  # noqa: E402
from tqdm import tqdm  # noqa: E402

from mjnav.cli import record_header, run_tool  # noqa: E402
from mjnav.errors import DecompositionError  # noqa: E402
from mjnav.importers.core import import_coacd_config, mesh_to_model, recentre  # noqa: E402
from mjnav.importers.mesh_io import SUPPORTED_SUFFIXES, load_mesh  # noqa: E402
from mjnav.scene.bundle import VISUAL_GROUP, write_bundle  # noqa: E402
from mjnav.scene.decompose import (  # noqa: E402
    CoacdConfig,
    decompose,
    footprint_agreement,
    symmetric_difference_fraction,
)
from mjnav.scene.furniture import FurnitureLibrary, _reference_mesh  # noqa: E402
from mjnav.scene.house import HouseConfig, generate_house, house_scene, split_seed  # noqa: E402
from mjnav.scene.layout_large import floor_area  # noqa: E402
from mjnav.scene.loader import load_bundle  # noqa: E402
from mjnav.scene.snapshots import SnapshotRenderer, room_poses  # noqa: E402
from mjnav.scene.templates_mesh import MESH_TEMPLATES  # noqa: E402


@dataclass
class BenchScenesConfig:
    only: str = ""  # "kit": the importer benchmark alone
    kit: str = "../shared/realdata/kenney-furniture-kit"  # a folder of meshes; "" to skip
    kit_unit_scale: float = 0.65  # the Kenney kit's unit is ≈ 0.65 m (chair 0.89 m tall)
    kit_up_axis: str = "y"
    kit_baseline: bool = True  # also the whole-mesh CoACD settings (slow: minutes per mesh)
    split: str = "val"
    num_houses: int = 5
    frames: int = 200
    width: int = 128
    height: int = 128


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def bench_conversion(seed: int, tmp: Path) -> dict:
    cache = CoacdConfig(cache_dir=str(tmp / "coacd"))

    def make(name: str):
        house = generate_house(seed, library=FurnitureLibrary(cache))
        return write_bundle(house_scene(house), tmp / name)

    _, cold = _timed(lambda: make("cold"))
    path, warm = _timed(lambda: make("warm"))
    return {
        "house_seed": seed,
        "generate_and_convert_cold_s": round(cold, 3),
        "generate_and_convert_cached_s": round(warm, 3),
        "bundle": str(path),
    }


def bench_coacd(tmp: Path) -> dict:
    cfg = CoacdConfig(cache_dir=str(tmp / "coacd_templates"))
    out = {}
    for t in MESH_TEMPLATES:
        mesh = _reference_mesh(t.name)
        parts, seconds = _timed(lambda mesh=mesh, name=t.name: decompose(mesh, cfg, name))
        out[t.name] = {
            "seconds": round(seconds, 3),
            "triangles": int(len(mesh.faces)),
            "parts": len(parts),
            "symmetric_difference": round(symmetric_difference_fraction(mesh, parts, 20000), 4),
            "hull_volume_ratio": round(sum(_hull_volume(p) for p in parts) / mesh.volume, 3),
        }
    return out


def _fidelity(mesh, model) -> dict:
    hulls = [p.points() for p in model.parts]
    return {
        "parts": len(hulls),
        "symmetric_difference": round(symmetric_difference_fraction(mesh, hulls, 20000), 4),
        "footprint": footprint_agreement(mesh, hulls),
    }


def _median(values: list[float], digits: int) -> float:
    return round(float(np.median(values)), digits)


def bench_kit(cfg: BenchScenesConfig, tmp: Path) -> dict:
    """The importer on every mesh of ``cfg.kit``: seconds cold / cached and fidelity, beside the
    whole-mesh CoACD settings (``CoacdConfig()``, what the importer used before) cold."""
    folder = Path(cfg.kit)
    files = sorted(f for f in folder.glob("*") if f.suffix.lower() in SUPPORTED_SUFFIXES)
    if not files:
        return {"skipped": f"no meshes in {folder.resolve()}"}
    rows = {}
    for k, f in enumerate(tqdm(files, desc="kit", unit="mesh")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = load_mesh(f, cfg.kit_unit_scale, cfg.kit_up_axis)
        recentre(mesh)
        row = {"triangles": int(len(mesh.faces))}
        settings = {"components": import_coacd_config(cache_dir=str(tmp / f"kit{k}"))}
        if cfg.kit_baseline:
            settings["whole_mesh"] = CoacdConfig(cache_dir=str(tmp / f"kit_whole{k}"))
        for label, coacd_cfg in settings.items():
            try:
                model, cold = _timed(
                    lambda c=coacd_cfg, m=mesh, n=f.stem: mesh_to_model(m, "other", c, n)
                )
            except DecompositionError as e:
                row[label] = {"cold_s": None, "error": str(e)[:120]}
                continue
            _, cached = _timed(
                lambda c=coacd_cfg, m=mesh, n=f.stem: mesh_to_model(m, "other", c, n)
            )
            row[label] = {
                "cold_s": round(cold, 3),
                "cached_s": round(cached, 3),
                **_fidelity(mesh, model),
                **(
                    {"pieces": model.info["decomposition"]} if "decomposition" in model.info else {}
                ),
            }
        rows[f.name] = row
    summary = {}
    for label in ("components", "whole_mesh"):
        tried = [r[label] for r in rows.values() if label in r]
        done = [t for t in tried if t["cold_s"] is not None]
        if not done:
            continue
        cold = [t["cold_s"] for t in done]
        summary[label] = {
            "meshes": len(tried),
            "failed": len(tried) - len(done),
            "cold_s_median": _median(cold, 3),
            "cold_s_max": round(float(np.max(cold)), 3),
            "cold_s_total": round(float(np.sum(cold)), 3),
            "symmetric_difference_median": _median([t["symmetric_difference"] for t in done], 4),
            "footprint_iou_median": _median([t["footprint"]["iou"] for t in done], 4),
        }
    return {
        "folder": str(folder.resolve()),
        "unit_scale": cfg.kit_unit_scale,
        "up_axis": cfg.kit_up_axis,
        "summary": summary,
        "meshes": rows,
    }


def _hull_volume(vertices: np.ndarray) -> float:
    from scipy.spatial import ConvexHull

    return float(ConvexHull(vertices).volume)


def bench_house_stats(cfg: BenchScenesConfig, tmp: Path, size: str) -> dict:
    """Means per house of one size preset: generation + conversion (warm CoACD cache), compile
    time, objects, geoms, triangles, rooms and floor area."""
    library = FurnitureLibrary(CoacdConfig(cache_dir=str(tmp / "coacd")))
    generate_house(split_seed(cfg.split, 0), HouseConfig(size=size), library)  # warm the cache
    rows = []
    for i in range(cfg.num_houses):
        t0 = time.perf_counter()
        house = generate_house(split_seed(cfg.split, i), HouseConfig(size=size), library)
        path = write_bundle(house_scene(house), tmp / f"{size}{i}")
        made_s = time.perf_counter() - t0
        _, compile_s = _timed(
            lambda path=path: mujoco.MjModel.from_xml_path(str(path / "scene.xml"))
        )
        stats = load_bundle(path).manifest["stats"]
        model = load_bundle(path).model
        rows.append(
            {
                "generate_and_convert_cached_s": made_s,
                "compile_s": compile_s,
                "rooms": len(house.layout.rooms),
                "floor_area_m2": floor_area(house.layout),
                "objects": len(house.objects),
                "geoms": stats["ngeom"],
                "visual_geoms": int((model.geom_group == VISUAL_GROUP).sum()),
                "visual_triangles": stats["visual_triangles"],
                "triangles": stats["triangles"],
            }
        )
    return {k: round(float(np.mean([r[k] for r in rows])), 4) for k in rows[0]}


def bench_render(bundle_path: str, cfg: BenchScenesConfig) -> dict:
    bundle = load_bundle(bundle_path)
    poses = room_poses(bundle, 1)[:1]
    with SnapshotRenderer(bundle, poses, cfg.width, cfg.height) as r:
        r.render(rgb=True)  # warm-up
        out = {}
        for name, modes in (
            ("depth_and_segmentation", ("segmentation", "depth")),
            ("rgb", ("rgb",)),
            ("rgb_depth_segmentation", ("segmentation", "depth", "rgb")),
        ):
            t0 = time.perf_counter()
            for _ in range(cfg.frames):
                for mode in modes:
                    r._pass(0, mode)
            out[f"{name}_fps"] = round(cfg.frames / (time.perf_counter() - t0), 1)
    return out


def run(cfg: BenchScenesConfig) -> dict:
    with tempfile.TemporaryDirectory(prefix="mjnav-bench-") as tmp:
        tmp = Path(tmp)
        kit = bench_kit(cfg, tmp) if cfg.kit else {"skipped": "kit=''"}
        if cfg.only == "kit":
            return {**record_header(), "importer_kit": kit}
        conversion = bench_conversion(split_seed(cfg.split, 0), tmp)
        result = {
            **record_header(),
            "importer_kit": kit,
            "conversion": {k: v for k, v in conversion.items() if k != "bundle"},
            "coacd_per_template_cold": bench_coacd(tmp),
            "per_house_mean": {
                size: bench_house_stats(cfg, tmp, size) for size in ("large", "small")
            },
            "render_single_camera": {
                "resolution": [cfg.width, cfg.height],
                **bench_render(conversion["bundle"], cfg),
            },
        }
    return result


ConfigStore.instance().store(name="bench_scenes_schema", node=BenchScenesConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="bench_scenes")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
