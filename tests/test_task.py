"""The multi-object task: geodesics, routes, metrics, stop rules, episodes."""

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from mjnav.errors import ConfigError
from mjnav.scene.grids import GridSpec
from mjnav.scene.loader import SceneBundle, load_bundle
from mjnav.task.episode import Episode, EpisodeFileError, load_episodes, save_episodes
from mjnav.task.generate import EpisodesConfig, run
from mjnav.task.geodesic import geodesic_field
from mjnav.task.goals import SceneGoals
from mjnav.task.metrics import aggregate, episode_metrics
from mjnav.task.tracker import EpisodeTracker, TaskConfig, wrong_stop_distance

CELL = 0.05


def _hand_bundle(nav: np.ndarray, objects: dict[int, tuple[str, np.ndarray]]) -> SceneBundle:
    """A bundle made by hand: a navigation grid and, per object, its view-point cells."""
    spec = GridSpec(np.zeros(2), CELL, nav.shape)
    ids = np.array(sorted(objects), dtype=np.int32)
    cells = [np.flatnonzero(objects[i][1] & nav) for i in ids]
    manifest = {"name": "hand", "objects": []}
    for i in ids:
        rr, cc = np.nonzero(objects[i][1])
        lo = spec.to_world(np.array([rr.min(), cc.min()]))
        hi = spec.to_world(np.array([rr.max(), cc.max()]))
        manifest["objects"].append(
            {
                "id": int(i),
                "category": objects[i][0],
                "room_id": 0,
                "bbox_min": [*lo, 0.0],
                "bbox_max": [*hi, 1.0],
            }
        )
    offsets = np.cumsum([0] + [len(c) for c in cells])
    return SceneBundle(
        Path("hand"),
        manifest,
        nav,
        np.zeros((1, 1), np.uint8),
        spec,
        spec,
        ids,
        np.concatenate(cells),
        offsets,
    )


def _disc(shape, rc, radius_cells):
    r, c = np.ogrid[: shape[0], : shape[1]]
    return (r - rc[0]) ** 2 + (c - rc[1]) ** 2 <= radius_cells**2


def test_geodesic_around_a_wall_matches_the_known_shortest_path():
    nav = np.ones((120, 120), dtype=bool)
    nav[0:80, 59:61] = False  # a wall from the top edge down to row 80
    target = np.zeros_like(nav)
    target[10, 90] = True
    field = geodesic_field(nav, target, CELL)
    # from (10, 30) the path bends round the wall's end: corner cells (80, 58) and (80, 61)
    a, b, t = np.array([10, 30]), np.array([80, 58]), np.array([10, 90])
    corner2 = np.array([80, 61])
    expected = (
        np.linalg.norm(b - a) + np.linalg.norm(corner2 - b) + np.linalg.norm(t - corner2)
    ) * CELL
    assert field[10, 30] == pytest.approx(expected, abs=CELL)
    assert field[10, 30] > 1.5 * np.linalg.norm(t - a) * CELL  # not through the wall


def test_geodesic_across_open_floor_is_straight_within_one_percent():
    nav = np.ones((200, 200), dtype=bool)
    target = np.zeros_like(nav)
    target[20, 20] = True
    field = geodesic_field(nav, target, CELL)
    for r, c in ((180, 180), (180, 60), (40, 190)):
        straight = np.hypot(r - 20, c - 20) * CELL
        assert field[r, c] == pytest.approx(straight, rel=0.01)


def test_unreachable_cells_are_infinite():
    nav = np.ones((50, 50), dtype=bool)
    nav[:, 25] = False
    target = np.zeros_like(nav)
    target[5, 5] = True
    field = geodesic_field(nav, target, CELL)
    assert np.isinf(field[5, 40]) and np.isfinite(field[40, 5])


def _two_chairs_and_a_table():
    """Open floor along a row: chair 1 at column 70, chair 2 at 160, the table at 190 (view
    points: discs of radius 3 cells)."""
    nav = np.ones((100, 200), dtype=bool)
    objects = {
        1: ("chair", _disc(nav.shape, (50, 70), 3)),
        2: ("chair", _disc(nav.shape, (50, 160), 3)),
        3: ("table", _disc(nav.shape, (50, 190), 3)),
    }
    return SceneGoals.from_bundle(_hand_bundle(nav, objects))


def test_shortest_route_takes_the_best_order_and_instances():
    goals = _two_chairs_and_a_table()
    # From column 100 the nearest target is chair 1 (27 cells west), but the best route runs
    # east: chair 2 (reached at column 157), then on from there to the table (column 187): 87
    # cells; chair 1 first would be 27 + 114.
    length, order, instances = goals.shortest_route(50 * 200 + 100, ["table", "chair"])
    assert (order, instances) == (["chair", "table"], [2, 3])
    assert length == pytest.approx(87 * CELL, abs=1e-9)
    # from column 180 the listed order is not the best either: the table first (7), then chair 2
    length, order, instances = goals.shortest_route(50 * 200 + 180, ["chair", "table"])
    assert (order, instances) == (["table", "chair"], [3, 2])
    assert length == pytest.approx((7 + 24) * CELL, abs=1e-9)


def test_metrics_match_hand_computed_values():
    m = episode_metrics(num_targets=2, num_reached=2, path_m=10.0, d_all_m=8.0, d_reached_m=8.0)
    assert m == pytest.approx({"success": 1.0, "progress": 1.0, "spl": 0.8, "ppl": 0.8})
    m = episode_metrics(2, 1, path_m=6.0, d_all_m=8.0, d_reached_m=3.0)
    assert m == pytest.approx({"success": 0.0, "progress": 0.5, "spl": 0.0, "ppl": 0.25})
    m = episode_metrics(3, 0, 4.0, 9.0, 0.0)
    assert m == pytest.approx({"success": 0.0, "progress": 0.0, "spl": 0.0, "ppl": 0.0})
    m = episode_metrics(2, 2, path_m=5.0, d_all_m=8.0, d_reached_m=8.0)  # shorter than d: capped
    assert m["spl"] == pytest.approx(1.0)
    agg = aggregate(
        [
            {
                "categories": ["chair", "table"],
                "success": 1.0,
                "progress": 1.0,
                "spl": 0.8,
                "ppl": 0.8,
            },
            {
                "categories": ["table", "chair"],
                "success": 0.0,
                "progress": 0.5,
                "spl": 0.0,
                "ppl": 0.25,
            },
            {
                "categories": ["bed", "sofa"],
                "success": 1.0,
                "progress": 1.0,
                "spl": 0.5,
                "ppl": 0.5,
            },
        ]
    )
    assert agg["overall"]["spl"][0] == pytest.approx(1.3 / 3)
    assert agg["per_combination"]["chair+table"]["episodes"] == 2
    assert agg["mean_over_combinations"]["success"] == pytest.approx((0.5 + 1.0) / 2)


def _episode(goals, start_rc, categories, d):
    spec = goals.bundle.nav_spec
    x, y = spec.to_world(np.array(start_rc))
    return Episode(
        "hand:0",
        "hand",
        [float(x), float(y), 0.0],
        [1, 0, 0, 0],
        categories,
        {},
        {"geodesic_distance": d, "start_yaw": 0.0},
    )


def _walk(tracker, goals, cells, stop_at_end=True):
    spec = goals.bundle.nav_spec
    for k, rc in enumerate(cells):
        x, y = spec.to_world(np.array(rc))
        action = 0 if (stop_at_end and k == len(cells) - 1) else 1
        if tracker.step(action, np.array([x, y, 0.0])):
            break


def test_stop_rules_oracle_and_own_stop():
    goals = _two_chairs_and_a_table()
    path = [(50, c) for c in range(51, 68)]  # up to chair 1's view points
    ep = _episode(goals, (50, 50), ["chair", "table"], 134 * CELL)
    own = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=False))
    _walk(own, goals, path[:-1], stop_at_end=False)
    assert own.reached == []  # standing there is not enough without stop
    _walk(own, goals, path[-1:], stop_at_end=True)
    assert own.reached == ["chair"] and not own.done
    oracle = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True))
    _walk(oracle, goals, path, stop_at_end=False)
    assert oracle.reached == ["chair"]
    wrong = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=False))
    _walk(wrong, goals, [(50, 51), (50, 52)], stop_at_end=True)
    assert wrong.done and wrong.result()["failure"] == "wrong_stop"
    assert wrong.result()["success"] == 0.0


def test_a_wrong_stop_records_the_nearest_remaining_target():
    goals = _two_chairs_and_a_table()
    ep = _episode(goals, (50, 50), ["chair", "table"], 134 * CELL)
    early = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=False))
    _walk(early, goals, [(50, 51), (50, 52)], stop_at_end=True)
    # chair 1's view points begin at column 67: 15 cells east of the stop
    cat, d, unit = early.result()["failure_detail"].split()
    assert (cat, unit) == ("chair", "m") and float(d) == pytest.approx(15 * CELL, abs=0.01)
    # once the chairs are done the table is what was missed, even where chair 2 is nearer
    late = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=False))
    _walk(late, goals, [(50, c) for c in range(51, 68)], stop_at_end=True)
    assert late.reached == ["chair"]
    _walk(late, goals, [(50, 150)], stop_at_end=True)
    cat, d, _ = late.result()["failure_detail"].split()
    assert cat == "table" and float(d) == pytest.approx(37 * CELL, abs=0.01)
    # a stop on a cell the body does not fit: measured from the nearest navigable cell, one row
    # off (16 columns and a row from chair 1's view points)
    goals.main_component[50, 30:53] = False
    off = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=False))
    _walk(off, goals, [(50, 51)], stop_at_end=True)
    cat, d, _ = off.result()["failure_detail"].split()
    assert cat == "chair" and float(d) == pytest.approx(np.hypot(16, 1) * CELL, abs=0.01)
    # the report reads the distance back from the detail
    assert wrong_stop_distance(off.result()) == float(d)
    assert wrong_stop_distance({"failure": "wrong_stop", "failure_detail": None}) is None
    assert wrong_stop_distance({"failure": "stuck", "failure_detail": "collisions"}) is None


def test_step_budget_per_target_and_in_all():
    goals = _two_chairs_and_a_table()
    ep = _episode(goals, (50, 50), ["chair", "table"], 134 * CELL)
    assert TaskConfig().budget(2) == 1000 and TaskConfig(max_steps_total=500).budget(2) == 500
    t = EpisodeTracker(ep, goals, TaskConfig(max_steps_per_target=3))
    _walk(t, goals, [(50, 50)] * 10, stop_at_end=False)
    assert t.steps == 6 and t.result()["failure"] == "step_budget"


def test_a_full_success_scores_spl_from_the_path_length():
    goals = _two_chairs_and_a_table()
    d, _, _ = goals.shortest_route(50 * 200 + 50, ["chair", "table"])
    ep = _episode(goals, (50, 50), ["chair", "table"], d)
    t = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True))
    _walk(t, goals, [(50, c) for c in range(51, 190)], stop_at_end=False)
    r = t.result()
    assert r["success"] == 1.0 and r["reached"] == ["chair", "table"]
    assert r["spl"] == pytest.approx(d / max(r["path_length_m"], d))
    assert 0.9 < r["spl"] <= 1.0


def test_trajectory_of_another_scene_is_refused():
    goals = _two_chairs_and_a_table()
    ep = _episode(goals, (50, 50), ["chair"], 1.0)
    ep.scene_id = "val_00007"
    with pytest.raises(ConfigError, match="is for scene val_00007"):
        EpisodeTracker(ep, goals, TaskConfig())


def test_episodes_round_trip_and_unreadable_files_are_named(tmp_path):
    ep = Episode(
        "s:1",
        "s",
        [1.0, 2.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        ["bed", "sofa"],
        {"bed": [{"object_id": 3, "position": [0, 0, 0]}]},
        {"geodesic_distance": 4.2, "start_yaw": 0.0},
    )
    path = save_episodes([ep], tmp_path / "e.json.gz")
    assert load_episodes(path) == [ep]
    with gzip.open(path, "rt") as f:
        assert json.load(f)["episodes"][0]["info"]["geodesic_distance"] == 4.2  # habitat's name
    (tmp_path / "bad.json.gz").write_bytes(b"not gzip")
    with pytest.raises(EpisodeFileError, match="bad.json.gz is unreadable"):
        load_episodes(tmp_path / "bad.json.gz")
    with pytest.raises(EpisodeFileError, match="does not exist"):
        load_episodes(tmp_path / "none.json.gz")


def test_generated_episodes_are_reachable_far_from_targets_and_resumable(
    tmp_path, one_house_episodes
):
    cfg = one_house_episodes(episodes_per_scene=20)
    scenes = cfg.scenes_folder()
    path = run(cfg)
    episodes = load_episodes(path)
    assert len(episodes) == 20
    goals = SceneGoals.from_bundle(load_bundle(scenes / "val_00000"))
    summary = json.loads((tmp_path / "e" / "summary.json").read_text())["scenes"]["val_00000"]
    supported = (
        summary["combinations"] - len(summary["missing"]) - len(summary["unreachable_start"])
    )
    per_combo = {}
    for e in episodes:
        per_combo[tuple(e.object_categories)] = per_combo.get(tuple(e.object_categories), 0) + 1
    assert len(per_combo) == supported >= 5  # spread over every combination the scene supports
    assert max(per_combo.values()) - min(per_combo.values()) <= 1
    for e in episodes:
        assert len(set(e.object_categories)) == 2
        start = goals.bundle.nav_spec.to_cell(np.array(e.start_position[:2]))
        flat = start[0] * goals.bundle.nav_spec.shape[1] + start[1]
        for c in e.object_categories:
            dist = goals.category_field(c).flat[flat]
            assert np.isfinite(dist) and dist >= 1.0
        assert np.isfinite(e.info["geodesic_distance"]) and e.info["geodesic_distance"] >= 1.0
    stamp = (tmp_path / "e" / "content" / "val_00000.json.gz").stat().st_mtime_ns
    assert load_episodes(run(cfg)) == episodes  # deterministic, and the scene was not redone
    assert (tmp_path / "e" / "content" / "val_00000.json.gz").stat().st_mtime_ns == stamp


def test_episode_config_errors():
    with pytest.raises(ConfigError, match="num_targets=3 must lie in 1..2"):
        EpisodesConfig(categories=["chair", "bed"], num_targets=3).validate()
    with pytest.raises(Exception, match="not one of the 27 categories"):
        EpisodesConfig(categories=["chair", "unicorn"]).validate()


def test_a_category_no_scene_can_reach_is_named(tmp_path, bundle):
    import shutil

    scenes = tmp_path / "scenes"
    shutil.copytree(bundle.path, scenes / "val_00000")
    cfg = EpisodesConfig(
        num_scenes=1,
        episodes_per_scene=4,
        categories=["chair", "structure"],
        num_targets=1,
        scenes_dir=str(scenes),
        output=str(tmp_path / "e"),
        progress=False,
    )
    with pytest.raises(ConfigError, match="no scene of split val has a reachable structure"):
        run(cfg)


def test_episodes_are_made_on_every_bundle_of_a_folder_whatever_their_names(tmp_path, bundle):
    """A folder of imported or converted houses (not ``<split>_<index>``): episodes on each
    bundle by name; a house lacking the targets gets none, and the tool says which it skipped."""
    import shutil
    import subprocess
    import sys

    import trimesh

    from mjnav.importers.mesh import import_mesh_file

    scenes = tmp_path / "houses"
    for name in ("kitchen_house", "my-flat"):
        shutil.copytree(bundle.path, scenes / name)
    box = tmp_path / "sink.obj"
    trimesh.creation.box(extents=(0.6, 0.5, 0.9)).export(box)
    import_mesh_file(box, scenes / "a_sink", category="sink")
    cfg = EpisodesConfig(
        episodes_per_scene=6, scenes_dir=str(scenes), output=str(tmp_path / "e"), progress=False
    )
    eps = load_episodes(run(cfg))
    assert {e.scene_id for e in eps} == {"kitchen_house", "my-flat"}
    summary = json.loads((tmp_path / "e" / "summary.json").read_text())
    assert sorted(summary["scenes"]) == ["a_sink", "kitchen_house", "my-flat"]
    assert (
        len(summary["scenes"]["a_sink"]["missing"]) == summary["scenes"]["a_sink"]["combinations"]
    )
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [
            sys.executable,
            str(root / "tools" / "generate_episodes.py"),
            f"scenes_dir={scenes}",
            "episodes_per_scene=6",
            f"output={tmp_path / 'e'}",
            "progress=false",
        ],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "a_sink: lacks a target of" in proc.stdout


def test_departure_registration_waits_until_the_agent_steps_off_the_view_points():
    goals = _two_chairs_and_a_table()
    ep = _episode(goals, (50, 50), ["chair", "table"], 134 * CELL)
    late = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True, oracle_register="departure"))
    _walk(late, goals, [(50, c) for c in range(51, 74)], stop_at_end=False)
    # on chair 1's view points (columns 67-73) the whole way: not registered yet
    assert late.reached == [] and late.pending == ["chair"] and late.standing_on() == ["chair"]
    _walk(late, goals, [(50, 74)], stop_at_end=False)
    assert late.reached == ["chair"] and late.pending == [] and late.standing_on() == []
    # the arrival mode registers the same visit at its first cell
    early = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True))
    _walk(early, goals, [(50, c) for c in range(51, 68)], stop_at_end=False)
    assert early.reached == ["chair"]
    # the budget's last step registers what the agent stands on
    short = TaskConfig(oracle_stop=True, oracle_register="departure", max_steps_total=17)
    last = EpisodeTracker(ep, goals, short)
    _walk(last, goals, [(50, c) for c in range(51, 68)], stop_at_end=False)
    assert last.done and last.reached == ["chair"] and last.result()["failure"] == "step_budget"
    with pytest.raises(ConfigError, match="oracle_register='later'.*arrival, departure"):
        EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True, oracle_register="later"))
