"""ProcTHOR houses in: multi-room houses written here from ProcTHOR's schema (procthor/utils/
types.py of allenai/procthor) with the asset entries of AI2's database they name
(tests/data/procthor_assets.json), converted and checked against the file — positions, the
frame change, doorways the agent drives through, bad input named."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from mjnav.errors import ConfigError
from mjnav.importers.procthor import import_procthor, load_asset_db, mjnav_yaw
from mjnav.scene.loader import load_bundle

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "tests" / "data" / "procthor_assets.json"
REAL = ROOT.parent / "shared" / "realdata" / "procthor" / "single_room_house.json"
H = 2.7  # wall height


def _tool(name: str, *args: str) -> subprocess.CompletedProcess:
    """``tools/<name>.py args…`` as a user runs it."""
    cmd = [sys.executable, str(ROOT / "tools" / f"{name}.py"), *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


def _v(x, y, z):
    return {"x": float(x), "y": float(y), "z": float(z)}


def _wall(room: str, a, b) -> dict:
    (x0, z0), (x1, z1) = a, b
    return {
        "id": f"wall|{room}|{x0:.2f}|{z0:.2f}|{x1:.2f}|{z1:.2f}",
        "roomId": room,
        "polygon": [_v(x0, 0, z0), _v(x1, 0, z1), _v(x0, H, z0), _v(x1, H, z1)],
    }


def _room(rid: str, kind: str, pts) -> tuple[dict, list[dict]]:
    room = {"id": rid, "roomType": kind, "floorPolygon": [_v(x, 0, z) for x, z in pts]}
    walls = [_wall(rid, pts[k], pts[(k + 1) % len(pts)]) for k in range(len(pts))]
    return room, walls


def _obj(oid: str, asset: str, x: float, z: float, rot: float, db) -> dict:
    h = db[asset]["size"][2]
    return {
        "id": oid,
        "assetId": asset,
        "position": _v(x, h / 2, z),
        "rotation": _v(0, rot, 0),
        "children": [],
        "kinematic": False,
    }


def _house(db) -> dict:
    """Three rooms, asymmetric: an L-shaped living room (0..8 × 0..6 minus its north-east
    corner), a kitchen north of it on the west (0..4 × 6..9), a bedroom east of the kitchen
    (4..8 × 4..9, its south part taking the living room's missing corner); doors between each."""
    living, lw = _room("room|1", "LivingRoom", [(0, 0), (8, 0), (8, 4), (4, 4), (4, 6), (0, 6)])
    kitchen, kw = _room("room|2", "Kitchen", [(0, 6), (4, 6), (4, 9), (0, 9)])
    bedroom, bw = _room("room|3", "Bedroom", [(4, 4), (8, 4), (8, 9), (4, 9)])
    walls = lw + kw + bw

    def door(did, wall_a, wall_b, x0, x1):
        return {
            "id": did,
            "assetId": "Doorway_1",
            "holePolygon": [_v(x0, 0, 0), _v(x1, 2.1, 0)],
            "wall0": wall_a["id"],
            "wall1": wall_b["id"],
            "room0": wall_a["roomId"],
            "room1": wall_b["roomId"],
            "openable": False,
            "openness": 0,
        }

    # living (0,6)-... its north wall (4,6)->(0,6); the kitchen's south wall (0,6)->(4,6)
    doors = [
        door("door|1|2", lw[4], kw[0], 1.0, 2.0),  # x 3..2 on the living's wall (4,6)->(0,6)
        door("door|1|3", lw[2], bw[0], 1.5, 2.5),  # on (8,4)->(4,4): x 6.5..5.5
        door("door|2|3", kw[1], bw[3], 1.0, 2.0),  # on (4,6)->(4,9): z 7..8
    ]
    windows = [
        {
            "id": "window|1",
            "assetId": "Window_1",
            "wall0": lw[0]["id"],
            "wall1": None,
            "holePolygon": [_v(2.0, 1.0, 0), _v(3.0, 2.0, 0)],
            "room0": "room|1",
        }
    ]
    objects = [
        _obj("Sofa|1", "RoboTHOR_sofa_alrid", 2.0, 1.0, 0, db),
        _obj("DiningTable|1", "Dining_Table_16_1", 6.0, 2.0, 30, db),  # rotated: asymmetric
        _obj("Chair|1", "Chair_002_1", 6.0, 0.6, 0, db),
        _obj("ArmChair|1", "ArmChair_213_1", 1.0, 4.5, 90, db),
        _obj("Fridge|1", "Fridge_1", 0.6, 8.5, 180, db),
        _obj("Toilet|1", "Toilet_1", 3.5, 8.5, 0, db),
        _obj("Bed|1", "Bed_1", 6.5, 7.5, 90, db),
        _obj("Dresser|1", "Dresser_205_1", 7.6, 5.0, 270, db),
        _obj("Plant|1", "Houseplant_1", 0.4, 0.4, 0, db),
        _obj("Desk|1", "Desk_204_1", 2.0, 7.0, 0, db),
    ]
    return {
        "rooms": [living, kitchen, bedroom],
        "walls": walls,
        "doors": doors,
        "windows": windows,
        "objects": objects,
        "metadata": {},
        "proceduralParameters": {},
    }


@pytest.fixture(scope="module")
def db():
    return load_asset_db(ASSETS)


@pytest.fixture(scope="module")
def house_file(db, tmp_path_factory):
    path = tmp_path_factory.mktemp("procthor") / "three_rooms.json"
    path.write_text(json.dumps(_house(db)))
    return path


@pytest.fixture(scope="module")
def converted(house_file, tmp_path_factory):
    return load_bundle(import_procthor(house_file, tmp_path_factory.mktemp("out") / "b", ASSETS))


def test_objects_land_where_the_file_puts_them_in_mjnavs_frame(converted, house_file, db):
    """mjnav x, y = THOR x, z; each object's bounding-box centre within 10 cm of its
    ``position``; categories from the object types; a THOR rotation of θ is a yaw of −θ."""
    house = json.loads(house_file.read_text())
    objs = {
        o["info"]["source_id"]: o
        for o in converted.objects.values()
        if "source_id" in o.get("info", {})
    }
    assert len(objs) == len(house["objects"])
    for o in house["objects"]:
        m = objs[o["id"]]
        centre = (np.array(m["bbox_min"][:2]) + np.array(m["bbox_max"][:2])) / 2
        assert np.linalg.norm(centre - [o["position"]["x"], o["position"]["z"]]) < 0.10, o["id"]
        bottom = o["position"]["y"] - db[o["assetId"]]["size"][2] / 2
        assert abs(m["bbox_min"][2] - bottom) < 0.02
    cats = {k: objs[k]["category"] for k in objs}
    assert cats["Sofa|1"] == "sofa" and cats["Bed|1"] == "bed" and cats["Chair|1"] == "chair"
    assert cats["DiningTable|1"] == "table" and cats["Dresser|1"] == "chest_of_drawers"
    assert mjnav_yaw(30) == pytest.approx(-np.pi / 6)
    table = objs["DiningTable|1"]
    assert table["yaw"] == pytest.approx(-np.pi / 6, abs=1e-6)
    # the L-shaped living room: its missing corner (north-east) is the bedroom's floor
    rooms = {r["source_id"]: r for r in converted.manifest["rooms"]}
    assert rooms["room|1"]["type"] == "living_room" and rooms["room|3"]["type"] == "bedroom"


def test_every_room_is_reachable_through_its_doors_and_walls_stand_elsewhere(converted):
    """The 0.18 m agent reaches every room from every other (one connected navigable region
    holds a cell of each); the walls between rooms block everywhere but at the doors."""
    nav, spec = converted.navigation.astype(bool), converted.nav_spec
    labels, _ = ndimage.label(nav)
    seeds = {"living": (2.0, 3.0), "kitchen": (2.0, 8.0), "bedroom": (6.0, 6.0)}
    comps = set()
    for name, xy in seeds.items():
        r, c = spec.to_cell(np.array(xy))
        assert nav[r, c], f"the middle of the {name} is not navigable"
        comps.add(labels[r, c])
    assert len(comps) == 1
    # the kitchen / living-room wall (y = 6) is closed at x = 0.5 and open at the door (x 2..3)
    for x, open_ in ((0.5, False), (2.5, True), (3.7, False)):
        r, c = spec.to_cell(np.array([x, 6.0]))
        assert nav[r - 2 : r + 3, c].any() == open_, x
    assert len(converted.manifest["doors"]) == 3
    assert {tuple(sorted(d["rooms"])) for d in converted.manifest["doors"]} == {
        (0, 1),
        (0, 2),
        (1, 2),
    }


def test_the_real_procthor_house_converts_on_the_command_line(tmp_path):
    """AI2's single-room house (../shared/realdata) through tools/convert.py, the mode read
    from the content; children (objects on the table) only when asked."""
    if not REAL.exists():
        pytest.skip("the shared real-data folder is not on this machine")
    for children, n in ((False, 10), (True, 17)):
        out = tmp_path / f"house_{children}"
        children_arg = f"children={str(children).lower()}"
        proc = _tool(
            "convert", f"input={REAL}", f"asset_db={ASSETS}", f"output={out}", children_arg
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        objs = [o for o in load_bundle(out).objects.values() if "assetId" in o.get("info", {})]
        assert len(objs) == n
    assert "became 'other'" in proc.stderr and "Cart ×1" in proc.stderr  # unmapped, reported


@pytest.mark.parametrize(
    "case, fix",
    [
        ("neither", r"(not|neither) a ProcTHOR house"),
        ("no_db", "asset_db=.*not found"),
        ("unknown_asset", "assetId 'Chair_999' is not in the asset database"),
        ("hole_outside", "door|1|2.*lies outside its wall"),
        ("bad_wall", "wall0 'wall|nowhere' is not one of the house's walls"),
    ],
)
def test_bad_input_is_named_in_one_line_and_leaves_no_bundle(case, fix, db, tmp_path):
    house = _house(db)
    asset_db = ASSETS
    if case == "neither":
        house = {"scenes": []}
    elif case == "no_db":
        asset_db = tmp_path / "missing.json"
    elif case == "unknown_asset":
        house["objects"][0]["assetId"] = "Chair_999"
    elif case == "hole_outside":
        house["doors"][0]["holePolygon"] = [_v(3.5, 0, 0), _v(4.5, 2.1, 0)]
    else:
        house["doors"][0]["wall0"] = "wall|nowhere"
    path = tmp_path / "house.json"
    path.write_text(json.dumps(house))
    out = tmp_path / "out"
    proc = _tool("convert", f"input={path}", f"asset_db={asset_db}", f"output={out}")
    lines = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert proc.returncode == 1 and len(lines) == 1 and "Traceback" not in proc.stderr
    import re

    assert re.search(fix, lines[0]), lines[0]
    assert not out.exists()
    with pytest.raises(ConfigError, match=fix):  # the library says the same
        import_procthor(path, out, asset_db)
    assert not out.exists()


def test_episodes_and_the_oracle_run_on_an_imported_house(converted, tmp_path):
    """Episodes made on the imported house (a folder of bundles named as their sources) and
    the oracle evaluation on them: the map is right, the doors passable, every target reached."""
    import shutil

    houses = tmp_path / "houses"
    shutil.copytree(converted.path, houses / "three_rooms")
    run = _tool
    eps = run(
        "generate_episodes",
        f"scenes_dir={houses}",
        "episodes_per_scene=12",
        "categories=[chair,table,sofa,bed]",
        f"output={tmp_path / 'eps'}",
        "progress=false",
    )
    assert eps.returncode == 0, eps.stderr[-2000:]
    ev = run(
        "evaluate",
        "method=oracle",
        f"episodes={tmp_path / 'eps' / 'episodes.json.gz'}",
        f"scenes_dir={houses}",
        "per_combination=0",
        "videos=0",
        "progress=false",
        f"output={tmp_path / 'eval'}",
    )
    assert ev.returncode == 0, ev.stderr[-2000:]
    records = [
        json.loads(s) for s in (tmp_path / "eval" / "results.jsonl").read_text().splitlines()
    ]
    assert len(records) == 24
    assert sum(r["success"] for r in records) >= 0.95 * len(records)


def test_a_folder_of_houses_converts_in_one_command_and_resumes(db, tmp_path):
    """input=<folder>: one bundle per house; a bad file is listed while the others convert;
    a rerun keeps the bundles already made (a killed run goes on with the rest)."""
    houses = tmp_path / "houses"
    houses.mkdir()
    for name in ("a", "b"):
        (houses / f"{name}.json").write_text(json.dumps(_house(db)))
    bad = _house(db)
    bad["objects"][0]["assetId"] = "Chair_999"
    (houses / "c.json").write_text(json.dumps(bad))
    out = tmp_path / "bundles"
    args = (f"input={houses}", f"asset_db={ASSETS}", f"output={out}")
    first = _tool("convert", *args)
    assert first.returncode == 1 and "failed: c.json: " in first.stderr
    assert "Chair_999" in first.stderr and "1 of 3 files" in first.stderr
    assert sorted(p.parent.name for p in out.glob("*/manifest.json")) == ["a", "b"]
    stamp = (out / "a" / "manifest.json").stat().st_mtime_ns
    (houses / "c.json").unlink()
    again = _tool("convert", *args)
    assert again.returncode == 0, again.stderr[-2000:]
    assert (out / "a" / "manifest.json").stat().st_mtime_ns == stamp  # kept, not made again
    assert "a: " in again.stdout and "b: " in again.stdout


def test_an_object_flush_against_a_wall_plane_moves_out_of_the_walls_thickness():
    """THOR's walls are planes: an object touching one would lie half a wall's thickness inside
    mjnav's wall (and its cells be approached from the room behind): it moves out, a little."""
    from mjnav.importers.procthor import MAX_WALL_SHIFT_M, WALL_THICKNESS_M, _off_walls
    from mjnav.scene.parts import box

    wall = box(2.0, 0.0, 0.0, 4.0, WALL_THICKNESS_M, 2.7)  # along x at y = 0
    size = np.array([1.0, 0.6, 0.8])
    x, y = _off_walls(1.0, 0.3, size, 0.0, [wall], 0.0)  # its back on the plane y = 0
    assert x == pytest.approx(1.0)
    assert y - 0.3 == pytest.approx(WALL_THICKNESS_M / 2 + 0.005)  # its back now off the wall
    # rotated by 90°: its 1.0 m side now across the wall
    x, y = _off_walls(1.0, 0.5, size, np.pi / 2, [wall], 0.0)
    assert y == pytest.approx(0.5 + WALL_THICKNESS_M / 2 + 0.005)
    # far inside the wall (a broken file): left where it is
    assert MAX_WALL_SHIFT_M < 0.355  # what it would take here
    assert _off_walls(1.0, 0.0, size, 0.0, [wall], 0.0) == (1.0, 0.0)
    # above a low wall piece (under a window): nothing to undo
    low = box(2.0, 0.0, 0.0, 4.0, WALL_THICKNESS_M, 0.9)
    assert _off_walls(1.0, 0.3, size, 0.0, [low], 1.2) == (1.0, 0.3)
