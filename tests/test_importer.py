"""Mesh, glTF-scene and room-scan import into scene bundles (mjnav.importers).

Every input mesh is built here with trimesh in tmp_path; nothing depends on external data.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from mjnav.errors import BundleError, ConfigError, MeshImportError
from mjnav.importers.convert import ConvertConfig, resolve_mode, run
from mjnav.importers.core import mesh_to_model
from mjnav.importers.gltf import import_gltf_scene
from mjnav.importers.mesh_io import load_mesh
from mjnav.importers.room import import_room_mesh
from mjnav.scene import atlas
from mjnav.scene.decompose import merge_cells
from mjnav.scene.loader import load_bundle

REPO = Path(__file__).resolve().parents[1]


def _box(extents, centre=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(centre)
    return mesh


def _u_shape() -> trimesh.Trimesh:
    """A watertight U (two posts on a base), 0.9 × 0.3 × 0.8 m: clearly not convex."""
    base = _box((0.9, 0.3, 0.2), (0, 0, 0.1))
    left = _box((0.2, 0.3, 0.6), (-0.35, 0, 0.5))
    right = _box((0.2, 0.3, 0.6), (0.35, 0, 0.5))
    return base.union(left).union(right)


def _cfg(tmp_path: Path, src: Path, coacd, **kw) -> ConvertConfig:
    return ConvertConfig(input=str(src), output=str(tmp_path / "bundle"), coacd=coacd, **kw)


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply"])
def test_single_mesh_round_trips_into_a_bundle(tmp_path, coacd_cache, suffix):
    src = tmp_path / f"office_chair{suffix}"
    _box((0.5, 0.5, 0.9), (3.0, -2.0, 5.0)).export(src)
    bundle = load_bundle(run(_cfg(tmp_path, src, coacd_cache)))
    objs = {o["category"]: o for o in bundle.manifest["objects"]}
    assert set(objs) == {"chair", "free-space"}
    chair = objs["chair"]
    np.testing.assert_allclose(chair["bbox_min"], [-0.25, -0.25, 0.0], atol=1e-3)  # recentred
    np.testing.assert_allclose(chair["bbox_max"], [0.25, 0.25, 0.9], atol=1e-3)
    assert chair["num_parts"] == 1 and not chair["decomposed"]  # a box stays one exact part
    assert bundle.manifest["rooms"][0]["type"] == "custom"
    np.testing.assert_allclose(bundle.manifest["rooms"][0]["rect"], [-1.75, -1.75, 1.75, 1.75])
    assert len(bundle.view_points(chair["id"])) > 0
    assert bundle.model.ngeom > 0


def test_explicit_category_and_unit_scale(tmp_path, coacd_cache):
    src = tmp_path / "thing.stl"
    _box((40.0, 60.0, 45.0)).export(src)  # centimetres
    cfg = _cfg(tmp_path, src, coacd_cache, category="stool", unit_scale=0.01)
    obj = load_bundle(run(cfg)).manifest["objects"][0]
    assert obj["category"] == "stool"
    size = np.subtract(obj["bbox_max"], obj["bbox_min"])
    np.testing.assert_allclose(size, [0.4, 0.6, 0.45], atol=1e-3)


def test_non_convex_mesh_gets_several_parts(coacd_cache):
    model = mesh_to_model(_u_shape(), "other", coacd_cache, "u_shape")
    assert model.decomposed and len(model.parts) > 1
    np.testing.assert_allclose(model.bounds[0][2], 0.0, atol=0.02)
    # The notch between the posts stays open: no part covers its centre.
    notch = np.array([[0.0, 0.0, 0.6]])
    from mjnav.scene.decompose import points_inside_hulls

    assert not points_inside_hulls(notch, [p.points() for p in model.parts])[0]


def test_convex_mesh_is_kept_exactly_as_one_part(coacd_cache):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    model = mesh_to_model(mesh, "other", coacd_cache, "ball")
    assert len(model.parts) == 1 and not model.decomposed
    np.testing.assert_allclose(model.bounds, [[-0.3, -0.3, 0.0], [0.3, 0.3, 0.6]], atol=1e-6)


def _gltf_scene(path: Path) -> Path:
    """Three named boxes; armchair_01 at glTF (1, 0, -2), the others near the origin."""
    scene = trimesh.Scene()
    chair = _box((0.6, 0.9, 0.6))  # 0.9 tall along glTF's +Y
    chair.visual.face_colors = [160, 40, 35, 255]
    placements = {
        "armchair_01": (chair, [1.0, 0.0, -2.0]),
        "Nightstand": (_box((0.4, 0.5, 0.4)), [-1.0, 0.0, 0.0]),
        "blob": (_box((0.3, 0.3, 0.3)), [0.0, 0.0, 1.0]),
    }
    for name, (mesh, t) in placements.items():
        T = np.eye(4)
        T[:3, 3] = t
        scene.add_geometry(mesh, node_name=name, geom_name=f"mesh_{name}", transform=T)
    scene.export(path)
    return path


def test_gltf_scene_objects_categories_and_y_up(tmp_path, coacd_cache):
    src = _gltf_scene(tmp_path / "scene.glb")
    assert resolve_mode(ConvertConfig(input=str(src), output="x")) == "scene"
    with pytest.warns(UserWarning, match="blob"):
        out = run(_cfg(tmp_path, src, coacd_cache, up_axis="y"))
    manifest = load_bundle(out).manifest
    objects = {o["info"]["node"]: o for o in manifest["objects"] if "node" in o.get("info", {})}
    assert {k: o["category"] for k, o in objects.items()} == {
        "armchair_01": "chair",
        "Nightstand": "chest_of_drawers",
        "blob": "other",
    }
    # glTF (x, y, z) → MuJoCo (-x, z, y): glTF's forward +Z becomes mjnav's front +y. The lowest
    # object (the chair, bottom at glTF y = -0.45) stands on z = 0, so every z is shifted by 0.45.
    chair = objects["armchair_01"]
    np.testing.assert_allclose(chair["position"], [-1.0, -2.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(chair["bbox_max"], [-0.7, -1.7, 0.9], atol=1e-3)
    np.testing.assert_allclose(objects["Nightstand"]["position"], [1.0, 0.0, 0.2], atol=1e-3)
    np.testing.assert_allclose(objects["blob"]["position"], [0.0, 1.0, 0.3], atol=1e-3)
    # the chair's colour → the nearest palette material, drawn from its block of the colour atlas
    u, v = atlas.texcoord("fabric_red")
    chair_obj = (out / "assets" / f"o{chair['id']}_v0.obj").read_text()
    assert f"vt {u:.6f} {v:.6f}" in chair_obj


def test_gltf_scene_mapping_file_overrides_names(tmp_path, coacd_cache):
    src = _gltf_scene(tmp_path / "scene.glb")
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"blob": "plant"}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no unknown names left → no warning
        out = import_gltf_scene(src, tmp_path / "b", mapping, coacd_cfg=coacd_cache)
    cats = sorted(o["category"] for o in load_bundle(out).manifest["objects"])
    assert cats == ["chair", "chest_of_drawers", "free-space", "plant"]
    mapping.write_text(json.dumps({"blob": "spaceship"}))
    with pytest.raises(ConfigError, match="spaceship"):
        import_gltf_scene(src, tmp_path / "c", mapping, coacd_cfg=coacd_cache)


def _room(path: Path) -> Path:
    """A 4 × 3 × 2.5 m room: floor slab and four 0.1 m walls as separate boxes, open inside."""
    parts = [
        _box((4.0, 3.0, 0.05), (2.0, 1.5, -0.025)),
        _box((4.0, 0.1, 2.5), (2.0, 0.05, 1.25)),
        _box((4.0, 0.1, 2.5), (2.0, 2.95, 1.25)),
        _box((0.1, 3.0, 2.5), (0.05, 1.5, 1.25)),
        _box((0.1, 3.0, 2.5), (3.95, 1.5, 1.25)),
        _box((0.8, 0.6, 0.75), (3.0, 2.0, 0.375)),  # a table-like block in one corner
    ]
    trimesh.util.concatenate(parts).export(path)
    return path


def test_room_mesh_keeps_its_inside_navigable(tmp_path):
    src = _room(tmp_path / "living_scan.obj")
    assert resolve_mode(ConvertConfig(input=str(src), output="x")) == "room"
    bundle = load_bundle(import_room_mesh(src, tmp_path / "room"))
    spec, nav = bundle.nav_spec, bundle.navigation

    def navigable(x: float, y: float) -> bool:
        r, c = spec.to_cell(np.array([x, y]))
        return bool(nav[r, c])

    # The floor moved to z = 0 (the slab's bottom at -0.05) → x, y unchanged.
    assert navigable(1.5, 1.5) and navigable(1.0, 0.8)
    assert not navigable(0.05, 1.5) and not navigable(2.0, 2.95)  # walls
    assert not navigable(3.0, 2.0)  # the block
    structure = [o for o in bundle.manifest["objects"] if o["category"] == "structure"]
    assert len(structure) == 1 and 4 <= structure[0]["num_parts"] < 40  # merged boxes, no CoACD
    assert bundle.manifest["rooms"][0]["rect"] == pytest.approx([0.0, 0.0, 4.0, 3.0], abs=1e-3)


def test_merge_cells_covers_exactly_the_occupied_cells():
    rng = np.random.default_rng(0)
    occupied = rng.random((30, 40)) < 0.3
    occupied[5:15, 10:20] = True
    cover = np.zeros_like(occupied, dtype=int)
    for r0, r1, c0, c1 in merge_cells(occupied):
        cover[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(cover, occupied.astype(int))  # no gaps, no overlaps


def test_missing_file_is_named(tmp_path, coacd_cache):
    src = tmp_path / "nowhere" / "chair.obj"
    with pytest.raises(MeshImportError, match=r"nowhere.*does not exist"):
        run(_cfg(tmp_path, src, coacd_cache))


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".glb"])
def test_empty_file_is_named(tmp_path, coacd_cache, suffix):
    src = tmp_path / f"empty{suffix}"
    src.write_bytes(b"")
    with pytest.raises(MeshImportError, match=f"empty{suffix}"):
        run(_cfg(tmp_path, src, coacd_cache, mode="mesh", up_axis="y" if suffix == ".glb" else "z"))


def test_unsupported_extension(tmp_path):
    src = tmp_path / "chair.fbx"
    src.write_text("x")
    with pytest.raises(MeshImportError, match=r"chair\.fbx.*\.obj"):
        load_mesh(src)
    xml = tmp_path / "chair.xml"
    xml.write_text("<mujoco/>")
    with pytest.raises(MeshImportError, match="mode=mjcf"):
        load_mesh(xml)  # a mesh reader handed an MJCF model says where it goes


def test_flat_mesh_is_rejected(tmp_path):
    src = tmp_path / "flat.obj"
    src.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    with pytest.raises(MeshImportError, match="flat.obj"):
        load_mesh(src)


def test_degenerate_faces_are_removed_with_a_warning(tmp_path):
    src = tmp_path / "box.obj"
    good = _box((1.0, 1.0, 1.0))
    lines = [f"v {x} {y} {z}" for x, y, z in good.vertices]
    lines += ["v 0 0 0.5", "v 0 0 0.6", "v 0 0 0.7"]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in good.faces]
    lines += ["f 9 10 11", "f 2 2 3"]  # collinear, and a repeated vertex
    src.write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match="removed 2 zero-area faces of 14"):
        mesh = load_mesh(src)
    assert len(mesh.faces) == 12 and mesh.is_watertight and len(mesh.vertices) == 8


def test_unknown_category_lists_the_valid_ones(tmp_path, coacd_cache):
    src = tmp_path / "x.stl"
    _box((0.5, 0.5, 0.5)).export(src)
    match = r"category='armchair'.*chest_of_drawers.*did you mean category=chair"
    with pytest.raises(ConfigError, match=match):
        run(_cfg(tmp_path, src, coacd_cache, category="armchair"))


def test_existing_output_needs_overwrite(tmp_path, coacd_cache):
    src = tmp_path / "table.stl"
    _box((1.2, 0.8, 0.75)).export(src)
    cfg = _cfg(tmp_path, src, coacd_cache)
    out = run(cfg)
    with pytest.raises(BundleError, match=str(out)):
        run(cfg)
    cfg.overwrite = True
    assert run(cfg) == out


BAD_VALUES = [("unit_scale", 0.0), ("unit_scale", -1.0), ("up_axis", "x"), ("mode", "zip")]


@pytest.mark.parametrize(("field", "value"), BAD_VALUES)
def test_bad_config_values_name_the_field(tmp_path, coacd_cache, field, value):
    src = tmp_path / "table.stl"
    _box((1.2, 0.8, 0.75)).export(src)
    with pytest.raises(ConfigError, match=field):
        run(_cfg(tmp_path, src, coacd_cache, **{field: value}))


def test_millimetre_mesh_warns_with_its_extent(tmp_path, coacd_cache):
    src = tmp_path / "table.stl"
    _box((500.0, 300.0, 200.0)).export(src)
    with pytest.warns(UserWarning, match=r"500 m.*unit_scale=0\.001"):
        load_mesh(src)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh = load_mesh(src, unit_scale=0.001)
    np.testing.assert_allclose(mesh.extents, [0.5, 0.3, 0.2])


def test_tiny_mesh_warns(tmp_path):
    src = tmp_path / "chair.stl"
    _box((0.005, 0.005, 0.009)).export(src)
    with pytest.warns(UserWarning, match="larger unit_scale"):
        load_mesh(src)


def _tool(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run(
        [sys.executable, str(REPO / "tools" / "convert.py"), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )


def test_convert_tool_resolves_paths_from_the_callers_folder(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    _box((0.5, 0.4, 0.45)).export(work / "stool.stl")
    cache = f"coacd.cache_dir={tmp_path / 'cache'}"
    proc = _tool("input=stool.stl", "output=out/stool", cache, cwd=work)
    assert proc.returncode == 0, proc.stderr
    assert (work / "out" / "stool" / "manifest.json").exists()
    assert "stool×1" in proc.stdout and "collision parts" in proc.stdout
    # Hydra wrote nothing beside them: no outputs/, no .hydra/, no log.
    assert sorted(p.name for p in work.iterdir()) == ["out", "stool.stl"]
    proc = _tool("input=missing.stl", "output=out/x", cache, cwd=work)
    assert proc.returncode == 1
    assert "missing.stl" in proc.stderr and "Traceback" not in proc.stderr
