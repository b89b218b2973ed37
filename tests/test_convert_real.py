"""The conversion tool on inputs like real users have (issue: real furniture and rooms): meshes in
pieces with open bottoms, MJCF models, open-sided scans with slab floors, Latin-1 OBJ files,
files with the wrong extension, Z-up files read as Y-up. Every input is built here.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from mjnav.errors import BundleError, ConfigError, MeshImportError
from mjnav.importers.convert import ConvertConfig, resolve_mode, run
from mjnav.importers.core import import_coacd_config, mesh_to_model
from mjnav.importers.mesh_io import load_mesh
from mjnav.importers.room import floor_height, import_room_mesh
from mjnav.scene.decompose import (
    box_cover,
    close_holes,
    decompose_components,
    footprint_agreement,
    reduce_hull,
    symmetric_difference_fraction,
)
from mjnav.scene.loader import load_bundle
from mjnav.sim.agent import AgentConfig
from mjnav.sim.world import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, World


def _box(extents, centre=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(centre)
    return mesh


def _open_bottom(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` without its downward faces (how low-poly kits leave the bottoms of legs)."""
    mesh = mesh.copy()
    mesh.update_faces(mesh.face_normals[:, 2] > -0.99)
    mesh.remove_unreferenced_vertices()
    return mesh


def _table_in_pieces() -> trimesh.Trimesh:
    """A 1.2 × 0.8 × 0.75 m table: a top and four legs as separate open-bottomed pieces."""
    top = _box((1.2, 0.8, 0.05), (0, 0, 0.725))
    legs = [
        _box((0.06, 0.06, 0.7), (sx * 0.55, sy * 0.35, 0.35)) for sx in (-1, 1) for sy in (-1, 1)
    ]
    return trimesh.util.concatenate([top, *(_open_bottom(leg) for leg in legs)])


@pytest.fixture
def pieces_cfg(coacd_cache):
    return import_coacd_config(cache_dir=coacd_cache.cache_dir)


def test_pieces_close_to_their_hull_become_their_hull_without_coacd(pieces_cfg):
    mesh = _table_in_pieces()
    hulls, report = decompose_components(mesh, pieces_cfg, "table")
    assert report.components == 5 and report.hulls == 5 and report.coacd == 0
    assert symmetric_difference_fraction(mesh, hulls, 20000) < 0.02  # exact up to sampling
    assert footprint_agreement(mesh, hulls)["iou"] == 1.0
    # a second call reads the cache: the same parts
    again, report2 = decompose_components(mesh, pieces_cfg, "table")
    assert report2 == report and all(np.allclose(a, b) for a, b in zip(hulls, again, strict=True))


def test_a_non_convex_piece_goes_to_coacd_and_a_flat_decal_inside_is_dropped(pieces_cfg):
    base = _box((0.9, 0.3, 0.2), (0, 0, 0.1))
    u = base.union(_box((0.2, 0.3, 0.6), (-0.35, 0, 0.5))).union(
        _box((0.2, 0.3, 0.6), (0.35, 0, 0.5))
    )
    decal = trimesh.Trimesh([[-0.2, -0.05, 0.2], [0.2, -0.05, 0.2], [0.2, 0.05, 0.2]], [[0, 1, 2]])
    mesh = trimesh.util.concatenate([u, decal])
    hulls, report = decompose_components(mesh, pieces_cfg, "u")
    assert report.coacd == 1 and report.flat == 1 and report.flat_inside == 1
    assert len(hulls) >= 2 and symmetric_difference_fraction(u, hulls, 20000) < 0.2


def test_an_open_sheet_is_covered_by_few_boxes_not_filled(pieces_cfg):
    # a blanket: a draped open surface (a heightfield with a fold), no volume
    x, y = np.meshgrid(np.linspace(0, 1.6, 17), np.linspace(0, 1.4, 15))
    z = 0.5 + 0.15 * np.exp(-((x - 0.8) ** 2) / 0.02)
    r, c = np.indices((14, 16))
    a = (r * 17 + c).ravel()
    faces = np.concatenate(
        [np.column_stack([a, a + 1, a + 18]), np.column_stack([a, a + 18, a + 17])]
    )
    vertices = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    sheet = trimesh.Trimesh(vertices, faces, process=False)
    hulls, report = decompose_components(sheet, pieces_cfg, "blanket")
    assert report.sheets == 1 and report.coacd == 0
    assert len(hulls) <= pieces_cfg.sheet_max_boxes
    top = max(h[:, 2].max() for h in hulls)
    assert top == pytest.approx(0.65, abs=0.1)  # boxes follow the sheet
    assert footprint_agreement(sheet, hulls, band_m=(0.0, 1.0))["missing_cells"] == 0


def test_coacd_out_of_time_falls_back_to_boxes_and_is_not_cached(pieces_cfg, tmp_path):
    base = _box((0.9, 0.3, 0.2), (0, 0, 0.1))
    u = base.union(_box((0.2, 0.3, 0.6), (-0.35, 0, 0.5))).union(
        _box((0.2, 0.3, 0.6), (0.35, 0, 0.5))
    )
    cfg = replace(pieces_cfg, timeout_s=0.05, cache_dir=str(tmp_path / "c"))
    hulls, report = decompose_components(u, cfg, "u")
    assert report.timed_out == 1 and hulls
    assert footprint_agreement(u, hulls)["missing_cells"] == 0
    assert not list((tmp_path / "c").glob("pieces-*"))  # a later run tries CoACD again


def test_close_holes_makes_an_open_bottomed_box_watertight():
    piece = _open_bottom(_box((0.3, 0.3, 0.5)))
    assert not piece.is_watertight
    closed = close_holes(piece)
    assert closed.is_watertight and closed.volume == pytest.approx(0.3 * 0.3 * 0.5, rel=1e-6)


def test_reduce_hull_keeps_the_budget_and_the_extents():
    ball = trimesh.creation.icosphere(subdivisions=5, radius=0.4)  # 10,242 vertices
    v = reduce_hull(ball.vertices, 64)
    assert len(v) <= 64
    np.testing.assert_allclose(v.max(0) - v.min(0), [0.8, 0.8, 0.8], atol=0.02)


def test_box_cover_is_exact():
    occupied = np.random.default_rng(1).random((6, 7, 8)) < 0.4
    cover = np.zeros(occupied.shape, int)
    for lo, hi in box_cover(occupied):
        cover[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] += 1
    np.testing.assert_array_equal(cover, occupied.astype(int))


# --- MJCF input ----------------------------------------------------------------------------------


def _furniture_mjcf(path: Path) -> Path:
    """A dining table (box top + four cylinder legs, collision) and a chair (a visual mesh, a box
    for collision) built with MjSpec, plus a floor plane."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    table = spec.worldbody.add_body(name="dining_table", pos=[1.0, 0.0, 0.0])
    table.add_geom(
        name="top", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.6, 0.4, 0.025], pos=[0, 0, 0.725]
    )
    for k, (sx, sy) in enumerate([(-1, -1), (-1, 1), (1, -1), (1, 1)]):
        table.add_geom(
            name=f"leg{k}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[0.03, 0.35, 0],
            pos=[sx * 0.55, sy * 0.35, 0.35],
        )
    box = trimesh.creation.box((0.45, 0.45, 0.9))
    spec.add_mesh(
        name="chair_visual",
        uservert=box.vertices.ravel().tolist(),
        userface=box.faces.ravel().tolist(),
    )
    chair = spec.worldbody.add_body(name="chair_1", pos=[-0.8, 0.0, 0.45])
    chair.add_geom(
        name="chair_vis",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="chair_visual",
        contype=0,
        conaffinity=0,
        group=2,
        rgba=[0.6, 0.3, 0.1, 1],
    )
    chair.add_geom(
        name="chair_col",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.22, 0.22, 0.45],
        group=3,
        rgba=[1, 1, 1, 0],
    )
    path.write_text(spec.to_xml())
    return path


def test_an_mjspec_furniture_model_converts_and_an_agent_collides_with_it(tmp_path, pieces_cfg):
    src = _furniture_mjcf(tmp_path / "dining.xml")
    assert resolve_mode(ConvertConfig(input=str(src), output="x")) == "mjcf"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = run(ConvertConfig(input=str(src), output=str(tmp_path / "b"), coacd=pieces_cfg))
    assert any("plane" in str(w.message) for w in caught)
    bundle = load_bundle(out)
    objects = {o["category"]: o for o in bundle.manifest["objects"]}
    assert set(objects) == {"table", "chair", "free-space"}
    assert objects["table"]["num_parts"] == 5  # the model's own geoms, kept
    assert objects["chair"]["num_parts"] == 1
    # the agent drives at the table's long side from 1.5 m away and stops at it
    world = World(bundle, 1, AgentConfig())
    world.set_pose(0, 1.0, -1.6, np.pi / 2)
    collided = 0
    for _ in range(12):
        collided += int(world.step_actions(np.array([MOVE_FORWARD])).collided[0])
    y = world.poses[0, 1]
    assert collided >= 3
    assert y < -0.4 - 0.17  # the table's edge at y = -0.4, the body's radius ≈ 0.18 m


def test_mjcf_collision_decompose_and_bad_files(tmp_path, pieces_cfg):
    src = _furniture_mjcf(tmp_path / "dining.xml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = run(
            ConvertConfig(
                input=str(src), output=str(tmp_path / "b"), collision="decompose", coacd=pieces_cfg
            )
        )
    table = [o for o in load_bundle(out).manifest["objects"] if o["category"] == "table"][0]
    assert table["num_parts"] == 5  # five separate convex pieces → their hulls
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><geom type='box'/></worldbody>")
    with pytest.raises(MeshImportError, match="broken.xml"):
        run(ConvertConfig(input=str(bad), output=str(tmp_path / "c")))
    with pytest.raises(ConfigError, match="collision"):
        run(ConvertConfig(input=str(src), output=str(tmp_path / "d"), collision="hulls"))


# --- bundles agents cannot leave -----------------------------------------------------------------


def _drive_randomly(bundle, steps: int, seed: int = 0) -> np.ndarray:
    """Poses (steps, 3) of an agent driven by random actions, biased forward, from the most open
    navigable cell."""
    from conftest import open_spot

    world = World(bundle, 1, AgentConfig())
    x, y = open_spot(bundle, 0.3)
    world.set_pose(0, x, y, 0.3)
    rng = np.random.default_rng(seed)
    poses = []
    for action in rng.choice(
        [MOVE_FORWARD, TURN_LEFT, TURN_RIGHT], size=steps, p=[0.7, 0.15, 0.15]
    ):
        world.step_actions(np.array([action]))
        poses.append(world.poses[0].copy())
    return np.array(poses)


def _inside(poses: np.ndarray, rect, margin: float = 0.0) -> bool:
    x0, y0, x1, y1 = rect
    return bool(
        np.all((poses[:, 0] >= x0 - margin) & (poses[:, 0] <= x1 + margin))
        and np.all((poses[:, 1] >= y0 - margin) & (poses[:, 1] <= y1 + margin))
    )


def test_an_agent_never_leaves_a_one_object_bundle(tmp_path, pieces_cfg):
    src = tmp_path / "table.obj"
    _table_in_pieces().export(src)
    bundle = load_bundle(
        run(ConvertConfig(input=str(src), output=str(tmp_path / "b"), coacd=pieces_cfg))
    )
    rect = bundle.manifest["fence"]
    assert rect == bundle.manifest["rooms"][0]["rect"]
    poses = _drive_randomly(bundle, 600)
    assert _inside(poses, rect)  # the body's centre stays on the floor slab
    assert np.ptp(poses[:, 0]) > 1.0  # it did drive around


def _open_scan(path: Path, slab: float = 0.25) -> Path:
    """A 4 × 3 m room scan standing on a floor slab ``slab`` m thick, walls on three sides only
    (the fourth side open, as a partial scan leaves it), vertex-coloured."""
    parts = [
        _box((4.0, 3.0, slab), (2.0, 1.5, -slab / 2)),
        _box((4.0, 0.1, 2.5), (2.0, 0.05, 1.25)),
        _box((4.0, 0.1, 2.5), (2.0, 2.95, 1.25)),
        _box((0.1, 3.0, 2.5), (0.05, 1.5, 1.25)),
    ]
    mesh = trimesh.util.concatenate(parts)
    mesh.apply_translation([0, 0, 5.0])  # scans come in any height: the floor is found
    colours = np.tile([200, 40, 40, 255], (len(mesh.vertices), 1)).astype(np.uint8)
    colours[mesh.vertices[:, 2] < 5.0 + 0.01] = [60, 60, 200, 255]
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=colours)
    mesh.export(path)
    return path


def test_a_slab_floored_open_scan_is_navigable_coloured_and_fenced(tmp_path):
    src = _open_scan(tmp_path / "room_scan.ply")
    mesh = load_mesh(src, warn_open=False)
    assert floor_height(mesh) == pytest.approx(5.0, abs=1e-6)  # the slab's top, not its bottom
    bundle = load_bundle(import_room_mesh(src, tmp_path / "room"))
    navigable_m2 = bundle.navigation.sum() * bundle.nav_spec.cell_m**2
    assert navigable_m2 > 6.0  # most of the 12 m² (the slab is the floor, not an obstacle)
    room = [o for o in bundle.manifest["objects"] if o["category"] == "structure"][0]
    # the scan's red and blue (faces between them get their vertices' mean), not one wall colour
    assert {"fabric_red", "fabric_blue"} <= set(room["info"]["materials"])
    poses = _drive_randomly(bundle, 600, seed=1)
    assert _inside(poses, bundle.manifest["fence"])  # out through the open side: never


def test_a_room_too_narrow_for_the_agent_is_refused_with_the_reason(tmp_path):
    # a 0.3 m wide gap between two walls: the agent (radius 0.18 m) fits nowhere
    src = tmp_path / "gap_scan.obj"
    parts = [
        _box((0.5, 3.0, 0.05), (0, 0, -0.025)),
        _box((0.1, 3.0, 2.0), (-0.2, 0, 1.0)),
        _box((0.1, 3.0, 2.0), (0.2, 0, 1.0)),
    ]
    trimesh.util.concatenate(parts).export(src)
    with pytest.raises(BundleError, match=r"0\.00 m² of floor is navigable"):
        import_room_mesh(src, tmp_path / "r")
    assert not (tmp_path / "r").exists()
    from mjnav.scene.bundle import BundleConfig

    # a caller's own bundle settings are used as given: 0 switches the check off
    out = import_room_mesh(src, tmp_path / "s", bundle_cfg=BundleConfig(min_navigable_m2=0.0))
    assert load_bundle(out).navigation.sum() == 0


# --- saying what is done -------------------------------------------------------------------------


def _two_node_glb(path: Path) -> Path:
    scene = trimesh.Scene()
    scene.add_geometry(
        _box((2.0, 0.5, 0.4), (0, 0.2, 0.2)), node_name="sofa_seat", geom_name="seat"
    )
    scene.add_geometry(
        _box((2.0, 0.2, 0.8), (0, 0.4, 0.4)), node_name="sofa_back", geom_name="back"
    )
    scene.export(path)
    return path


def test_category_wins_over_auto_scene_mode_and_is_refused_where_it_cannot(tmp_path, pieces_cfg):
    src = _two_node_glb(tmp_path / "sofa.glb")
    assert resolve_mode(ConvertConfig(input=str(src), output="x")) == "scene"
    cfg = ConvertConfig(
        input=str(src), output=str(tmp_path / "b"), category="bed", coacd=pieces_cfg
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bundle = load_bundle(run(cfg))
    cats = sorted(o["category"] for o in bundle.manifest["objects"])
    assert cats == ["bed", "free-space"]  # one object, the category asked for
    with pytest.raises(ConfigError, match="categories="):
        run(replace(cfg, mode="scene", output=str(tmp_path / "c")))
    with pytest.raises(ConfigError, match="room"):
        run(replace(cfg, mode="room", output=str(tmp_path / "d")))


def test_a_latin1_obj_converts_and_a_png_named_obj_is_named(tmp_path, pieces_cfg):
    box = _box((0.5, 0.5, 0.45), (0, 0, 0.225))
    text = "# tabouret en chêne, fabriqué à Orléans\no Tabouret_chêne\n"
    text += "".join(f"v {x} {y} {z}\n" for x, y, z in box.vertices)
    text += "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in box.faces)
    src = tmp_path / "stool.obj"
    src.write_bytes(text.encode("latin-1"))
    with pytest.raises(UnicodeDecodeError):
        src.read_bytes().decode("utf-8")  # really not UTF-8
    bundle = load_bundle(
        run(ConvertConfig(input=str(src), output=str(tmp_path / "b"), coacd=pieces_cfg))
    )
    assert [o["category"] for o in bundle.manifest["objects"]][0] == "stool"
    png = tmp_path / "texture.obj"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    with pytest.raises(MeshImportError, match="PNG image"):
        run(ConvertConfig(input=str(png), output=str(tmp_path / "c"), category="stool"))


def test_nan_vertices_are_counted_in_a_warning(tmp_path):
    box = _box((0.5, 0.5, 0.5))
    v = box.vertices.copy()
    v[0] = np.nan
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [
        f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces
    ]
    src = tmp_path / "crate.obj"
    src.write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match=r"1 vertices are NaN.*removed the \d+ faces"):
        mesh = load_mesh(src, warn_open=False)
    assert np.isfinite(mesh.vertices).all() and len(mesh.faces) < 12


def test_a_chair_lying_on_its_back_warns_and_a_standing_one_does_not(tmp_path, pieces_cfg):
    standing = _box((0.45, 0.5, 0.9), (0, 0, 0.45))
    lying = _box((0.45, 0.9, 0.5), (0, 0, 0.25))  # a Z-up chair read as Y-up
    for name, mesh in (("standing", standing), ("lying", lying)):
        src = tmp_path / name / "chair.obj"
        src.parent.mkdir()
        mesh.export(src)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            run(ConvertConfig(input=str(src), output=str(tmp_path / name / "b"), coacd=pieces_cfg))
        flat = [w for w in caught if "lies flat" in str(w.message)]
        assert bool(flat) == (name == "lying"), [str(w.message) for w in caught]
    assert "up_axis" in str(flat[0].message)


def test_a_large_convex_mesh_becomes_one_hull_within_the_vertex_budget(pieces_cfg):
    ball = trimesh.creation.icosphere(subdivisions=6, radius=0.4)  # 81,920 triangles, open-free
    ball.update_faces(ball.face_normals[:, 2] > -0.999)  # one tiny hole: not watertight
    model = mesh_to_model(ball, "other", pieces_cfg, "ball")
    assert len(model.parts) == 1 and len(model.parts[0].points()) <= pieces_cfg.max_ch_vertex


def _degenerate_piece(rng: np.random.Generator) -> trimesh.Trimesh:
    """A random degenerate piece: flat in one axis (a plate, a decal), collinear (a wire), a
    point, zero-area triangles, a hair's thickness or a speck; single- or double-sided (a
    double-sided plate is closed: watertight with no volume)."""
    kind = rng.choice(["flat", "collinear", "point", "zero_area", "thin", "speck"])
    n = int(rng.integers(3, 12))
    v = rng.uniform(-0.3, 0.3, (n, 3))
    if kind == "flat":
        v[:, rng.integers(3)] = rng.uniform(-0.2, 0.2)
    elif kind == "collinear":
        d = np.eye(3)[rng.integers(3)] if rng.random() < 0.5 else rng.normal(size=3)
        v = rng.uniform(-0.3, 0.3, (n, 1)) * d / np.linalg.norm(d)
    elif kind == "point":
        v = np.zeros((n, 3))
    elif kind == "zero_area":
        v = np.repeat(v[:1], n, 0)
        v[1::2] += rng.uniform(-1e-7, 1e-7, 3)
    elif kind == "thin":
        v[:, rng.integers(3)] *= rng.uniform(1e-6, 0.02)
    else:
        v = rng.uniform(-1e-5, 1e-5, (n, 3))
    v = v + rng.uniform(-0.3, 0.3, 3)
    faces = np.array([[0, i, i + 1] for i in range(1, n - 1)])
    if rng.random() < 0.5:
        faces = np.vstack([faces, faces[:, ::-1]])
    return trimesh.Trimesh(v, faces, process=False)


def _compiles(model) -> None:
    """Every collision part of ``model`` compiled by MuJoCo (its qhull refuses flat meshes)."""
    spec = mujoco.MjSpec()
    for j, p in enumerate(model.parts):
        if p.kind == "mesh":
            mesh = spec.add_mesh()
            mesh.name = f"m{j}"
            mesh.uservert = np.asarray(p.vertices, float).flatten()
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"m{j}")
        else:
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=p.size / 2, pos=p.pos)
    spec.compile()


def test_a_thousand_degenerate_pieces_become_slabs_or_a_clear_error_never_a_traceback(pieces_cfg):
    """Degenerate pieces alone, beside a solid body, or two at once, after each up-axis turn:
    the model's parts are solids MuJoCo compiles, or a MeshImportError names the mesh."""
    from mjnav.importers.mesh_io import clean_mesh, up_axis_matrix
    from mjnav.scene.decompose import is_solid

    rng = np.random.default_rng(0)
    outcomes = {"model": 0, "refused": 0}
    for k in range(1000):
        pieces = [_degenerate_piece(rng)]
        if rng.random() < 0.7:
            pieces.append(_box((0.5, 0.4, 0.6), (0, 0, 0.3)))
        if rng.random() < 0.3:
            pieces.append(_degenerate_piece(rng))
        mesh = trimesh.util.concatenate(pieces)
        up = ["y", "z"][k % 2]  # the importer's up-axis turns (the flat axis is random)
        mesh.apply_transform(up_axis_matrix(up))
        name = f"piece{k}(up={up})"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                model = mesh_to_model(clean_mesh(mesh, name), "sink", pieces_cfg, name)
            except MeshImportError as e:
                assert name in str(e) and "\n" not in str(e)
                outcomes["refused"] += 1
                continue
        assert all(is_solid(p.points()) for p in model.parts), name
        _compiles(model)
        outcomes["model"] += 1
    # most pieces come with a body and convert; degenerate-only meshes are refused by name
    assert outcomes["model"] > 600 and outcomes["refused"] > 50, outcomes


def test_a_closed_flat_plate_in_a_real_file_converts_on_the_command_line(tmp_path):
    """A sink whose drain board is a double-sided plate (closed, no volume: what reached qhull's
    "initial simplex is flat" before), read Y-up at 0.65 m per unit, converts with exit 0; a
    file that is only such a plate is refused in one line."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    body = trimesh.creation.box(extents=(0.9, 0.8, 0.6))
    body.apply_translation((0, 0.4, 0))
    v = np.array([[-0.3, 0.8, 0.2], [0.3, 0.8, 0.2], [0.3, 0.8, 0.246]])  # 0.60 × 0 × 0.046
    f = np.array([[0, 1, 2]])
    plate = trimesh.Trimesh(v, np.vstack([f, f[:, ::-1]]), process=False)
    assert plate.is_watertight and abs(plate.volume) < 1e-12
    for name, meshes, ok in (("sink", [body, plate], True), ("plate", [plate], False)):
        path = tmp_path / f"{name}.glb"
        trimesh.Scene(meshes).export(path)
        proc = subprocess.run(
            [
                sys.executable,
                str(root / "tools" / "convert.py"),
                f"input={path}",
                f"output={tmp_path / name}",
                "up_axis=y",
                "unit_scale=0.65",
                "category=sink",
                f"coacd.cache_dir={tmp_path / 'cache'}",
            ],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
        if ok:
            assert proc.returncode == 0, proc.stderr[-2000:]
            load_bundle(tmp_path / name)
        else:
            assert proc.returncode == 1 and proc.stderr.strip().startswith("error:")
            assert not (tmp_path / name).exists()


KIT = Path(__file__).resolve().parents[2] / "shared" / "realdata" / "kenney-furniture-kit"


@pytest.mark.slow
@pytest.mark.skipif(not KIT.is_dir(), reason="the shared real-data folder is not on this machine")
def test_every_mesh_of_the_real_furniture_kit_converts(tmp_path, pieces_cfg):
    """The CC0 Kenney kit (../shared/realdata): every GLB, Y-up at 0.65 m per unit, with each
    category it could be given — a bundle, no traceback."""
    for path in sorted(KIT.glob("*.glb")):
        out = run(
            ConvertConfig(
                input=str(path),
                output=str(tmp_path / path.stem),
                up_axis="y",
                unit_scale=0.65,
                coacd=pieces_cfg,
            )
        )
        assert load_bundle(out).objects
