"""Exact shortest routes (mjnav.task.routes), the metrics' edge cases, honest intervals, and
the episode format's version."""

import gzip
import heapq
import itertools
import json

import numpy as np
import pytest
from test_task import CELL, _disc, _episode, _hand_bundle

from mjnav.scene.grids import main_component
from mjnav.scene.loader import load_bundle
from mjnav.stats import (
    bootstrap_interval,
    cluster_group_difference,
    interval,
    paired_difference,
    wilson_interval,
)
from mjnav.task.episode import EpisodeFileError, load_episodes, save_episodes
from mjnav.task.generate import run
from mjnav.task.goals import SceneGoals
from mjnav.task.metrics import episode_metrics
from mjnav.task.routes import RouteGraph
from mjnav.task.tracker import EpisodeTracker, TaskConfig

# --- an independent reference: Dijkstra in plain Python on the same 16-neighbour moves ---------


def _reference_distances(nav: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    rows, cols = nav.shape
    free = lambda r, c: 0 <= r < rows and 0 <= c < cols and nav[r, c]  # noqa: E731
    moves = [(dr, dc) for dr in range(-2, 3) for dc in range(-2, 3) if 0 < dr * dr + dc * dc <= 5]
    moves = [
        m for m in moves if not (abs(m[0]) == 2 and abs(m[1]) == 2) and m[0] ** 2 + m[1] ** 2 != 4
    ]
    dist = np.full(nav.shape, np.inf)
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for dr, dc in moves:
            rr, cc = r + dr, c + dc
            if not free(rr, cc):
                continue
            if abs(dr) == 2 and not (free(r + dr // 2, c) and free(r + dr // 2, c + dc)):
                continue
            if abs(dc) == 2 and not (free(r, c + dc // 2) and free(r + dr, c + dc // 2)):
                continue
            nd = d + np.hypot(dr, dc) * CELL
            if nd < dist[rr, cc]:
                dist[rr, cc] = nd
                heapq.heappush(heap, (nd, (rr, cc)))
    return dist


def _brute_force_route(nav, start_rc, view_points: dict[str, np.ndarray]) -> float:
    """min over orders and over every cell sequence of the sum of cell-to-cell distances."""
    cells = sorted({tuple(start_rc)} | {tuple(x) for v in view_points.values() for x in v})
    d = {x: _reference_distances(nav, x) for x in cells}
    best = np.inf
    for order in itertools.permutations(view_points):
        # layer by layer over explicit cells (exhaustive: every cell of every set is tried)
        costs = {tuple(start_rc): 0.0}
        for c in order:
            costs = {
                tuple(y): min(cost + d[x][tuple(y)] for x, cost in costs.items())
                for y in view_points[c]
            }
        best = min(best, min(costs.values()))
    return best


def _random_scene(seed: int):
    rng = np.random.default_rng(seed)
    nav = np.ones((18, 22), dtype=bool)
    for _ in range(3):  # walls with a gap
        if rng.random() < 0.5:
            c = rng.integers(3, 19)
            nav[:, c] = False
            nav[rng.integers(0, 16) :, c][:2] = True
        else:
            r = rng.integers(3, 15)
            nav[r, :] = False
            nav[r, rng.integers(0, 20) :][:2] = True
    free = np.argwhere(main_component(nav))  # targets and start where they can be reached
    cats = ["chair", "table", "bed"][: rng.integers(2, 4)]
    objects, k = {}, 1
    for c in cats:
        for _ in range(rng.integers(1, 4)):
            centre = free[rng.integers(len(free))]
            objects[k] = (c, _disc(nav.shape, centre, rng.integers(0, 3)) & nav)
            k += 1
    start = tuple(free[rng.integers(len(free))])
    return nav, objects, start


@pytest.mark.parametrize("seed", range(12))
def test_route_equals_brute_force_over_orders_and_view_point_cells(seed):
    nav, objects, start = _random_scene(seed)
    goals = SceneGoals.from_bundle(_hand_bundle(nav, objects))
    main = goals.main_component
    assert main[start] and len(goals.categories) >= 2
    cats = sorted(goals.categories)
    flat_start = start[0] * nav.shape[1] + start[1]
    route = goals.route(flat_start, cats, with_path=True)
    vps = {
        c: np.argwhere(np.isin(np.arange(nav.size), goals.view_points(c)).reshape(nav.shape))
        for c in cats
    }
    expected = _brute_force_route(main, start, vps)
    assert route.length_m == pytest.approx(expected, abs=1e-9)
    # the path it reports has that length, starts at the start and passes each reach cell
    rc = np.array(np.unravel_index(route.path_cells, nav.shape)).T
    assert np.linalg.norm(np.diff(rc, axis=0), axis=1).sum() * CELL == pytest.approx(expected)
    assert route.path_cells[0] == flat_start
    assert all(x in route.path_cells for x in route.reach_cells)
    assert [goals.instance_at(c, x) for c, x in zip(route.order, route.reach_cells, strict=True)]
    # reached() (a cached mask) says yes exactly on the instances' view points
    for c in cats:
        cells = {int(x) for i in goals.instances[c] for x in i.cells}
        assert [goals.reached(c, x) for x in range(nav.size)] == [
            x in cells for x in range(nav.size)
        ]
    assert not goals.reached("no-such-category", flat_start)


@pytest.mark.parametrize("seed", range(6))
def test_route_is_never_shorter_than_the_set_to_set_bound_nor_the_first_leg(seed):
    nav, objects, start = _random_scene(100 + seed)
    goals = SceneGoals.from_bundle(_hand_bundle(nav, objects))
    assert goals.main_component[start] and len(goals.categories) >= 2
    graph, cats = goals.graph, sorted(goals.categories)
    flat_start = start[0] * nav.shape[1] + start[1]
    route = goals.route(flat_start, cats)
    d_start = graph.distances(graph.nodes([flat_start]))[0]
    fields = {c: graph.distances(graph.nodes(goals.view_points(c)))[0] for c in cats}
    sets = {c: graph.nodes(goals.view_points(c)) for c in cats}
    # the old definition: each leg from the cell of the previous set nearest to the next set
    bound = min(
        d_start[sets[o[0]]].min() + sum(fields[b][sets[a]].min() for a, b in itertools.pairwise(o))
        for o in itertools.permutations(cats)
    )
    nearest = min(d_start[sets[c]].min() for c in cats)
    assert route.length_m >= bound - 1e-9
    assert route.length_m >= nearest - 1e-9
    # and never shorter than the straight line to the nearest view point
    xy = np.argwhere(
        np.isin(
            np.arange(nav.size), np.concatenate(list(goals.view_points(c) for c in cats))
        ).reshape(nav.shape)
    )
    assert route.length_m >= np.linalg.norm(xy - np.array(start), axis=1).min() * CELL - 1e-9


def test_open_floor_route_walks_on_from_where_the_first_target_was_reached():
    # view-point discs of 1 m round objects at x = 5 m and x = 10 m, start at x = 2 m
    nav = np.ones((80, 260), dtype=bool)
    objects = {
        1: ("chair", _disc(nav.shape, (40, 100), 20)),
        2: ("table", _disc(nav.shape, (40, 200), 20)),
    }
    goals = SceneGoals.from_bundle(_hand_bundle(nav, objects))
    d, order, instances = goals.shortest_route(40 * 260 + 40, ["table", "chair"])
    assert d == pytest.approx(7.0, abs=CELL)  # the set-to-set bound said 2 + 3 = 5 m
    assert (order, instances) == (["chair", "table"], [1, 2])
    ep = _episode(goals, (40, 40), ["chair", "table"], d)
    walker = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True))
    for c in range(41, 200):
        if walker.step(1, np.array([*goals.bundle.nav_spec.to_world(np.array([40, c])), 0.0])):
            break
    r = walker.result()
    assert r["success"] == 1.0 and r["spl"] == pytest.approx(1.0, abs=0.01)


def test_knight_moves_do_not_cut_a_blocked_corner():
    nav = np.ones((3, 3), dtype=bool)
    nav[0, 1] = False
    g = RouteGraph(nav, 1.0)
    d = g.distances(g.nodes([0]))[0]  # from (0, 0)
    to = lambda r, c: d[g.node_of[r * 3 + c]]  # noqa: E731
    assert to(1, 2) == pytest.approx(1 + np.sqrt(2))  # not the knight move √5 over (0, 1)
    assert to(2, 1) == pytest.approx(np.sqrt(5))  # over (1, 0) and (1, 1): free
    assert to(2, 2) == pytest.approx(2 * np.sqrt(2))


def test_an_agent_walking_the_stored_path_scores_full_spl(one_house_episodes):
    cfg = one_house_episodes(episodes_per_scene=12)
    episodes = load_episodes(run(cfg))
    goals = SceneGoals.from_bundle(load_bundle(cfg.scenes_folder() / "val_00000"))
    spec = goals.bundle.nav_spec
    for ep in episodes:
        way = np.array(ep.info["shortest_path"])
        assert np.allclose(way[0], ep.start_position[:2], atol=1e-3)
        length = np.linalg.norm(np.diff(way, axis=0), axis=1).sum()
        assert length == pytest.approx(ep.info["geodesic_distance"], abs=0.005)
        for oracle in (True, False):
            t = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=oracle))
            for a, b in itertools.pairwise(way):
                n = max(1, int(np.ceil(np.linalg.norm(b - a) / 0.02)))
                for s in np.linspace(0, 1, n + 1)[1:]:
                    p = a + s * (b - a)
                    cell = spec.to_cell(p)
                    flat = int(cell[0] * spec.shape[1] + cell[1])
                    on_target = any(goals.reached(c, flat) for c in t.remaining)
                    action = 0 if (not oracle and on_target and s == 1.0) else 1
                    if t.step(action, np.array([*p, 0.0])):
                        break
                if t.done:
                    break
            r = t.result()
            assert r["success"] == 1.0, (ep.episode_id, oracle, r)
            assert r["spl"] >= 0.97


# --- metrics: PPL never above Progress, SPL never above Success --------------------------------


def test_ppl_never_exceeds_progress_on_the_edge_cases():
    # d' = 0 (the episode started on a view point) and the agent walked on: nothing earned by walking
    m = episode_metrics(2, 1, 5.0, 8.0, 0.0)
    assert m["progress"] == 0.5 and m["ppl"] == 0.0
    # solved where it starts: nothing to walk, nothing walked
    m = episode_metrics(1, 1, 0.0, 0.0, 0.0)
    assert m == {"success": 1.0, "progress": 1.0, "spl": 1.0, "ppl": 1.0}
    rng = np.random.default_rng(0)
    for _ in range(2000):
        n = int(rng.integers(1, 4))
        k = int(rng.integers(0, n + 1))
        p, d_all = (
            rng.choice([0.0, 1.0]) * rng.random() * 10,
            rng.choice([0.0, 1.0]) * rng.random() * 10,
        )
        d_reached = min(d_all, rng.random() * 10) * (k > 0)
        m = episode_metrics(n, k, p, d_all, d_reached)
        assert 0 <= m["ppl"] <= m["progress"] and 0 <= m["spl"] <= m["success"]


def _table_goals():
    nav = np.ones((60, 200), dtype=bool)
    objects = {
        1: ("chair", _disc(nav.shape, (30, 40), 6)),
        2: ("table", _disc(nav.shape, (30, 170), 6)),
    }
    return SceneGoals.from_bundle(_hand_bundle(nav, objects))


def _step_along(t, goals, cols, last_action=1):
    spec = goals.bundle.nav_spec
    for k, c in enumerate(cols):
        action = last_action if k == len(cols) - 1 else 1
        if t.step(action, np.array([*spec.to_world(np.array([30, c])), 0.0])):
            break


def test_ppl_when_the_episode_starts_on_a_view_point():
    goals = _table_goals()
    d = goals.shortest_route(30 * 200 + 40, ["chair", "table"])[0]
    ep = _episode(goals, (30, 40), ["chair", "table"], d)
    t = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True))
    assert t.reached == ["chair"]  # registered at step 0
    _step_along(t, goals, range(39, 20, -1))  # walks away, reaches nothing more
    t.fail("stuck")
    r = t.result()
    assert r["reached_route_m"] == 0.0 and r["progress"] == 0.5 and r["ppl"] == 0.0


def test_ppl_after_one_target_then_timeout_and_after_an_early_stop():
    goals = _table_goals()
    ep = _episode(
        goals,
        (30, 100),
        ["chair", "table"],
        goals.shortest_route(30 * 200 + 100, ["chair", "table"])[0],
    )
    t = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True, max_steps_total=80))
    _step_along(
        t, goals, [*range(101, 165), *([164] * 40)]
    )  # table reached, then the budget runs out
    r = t.result()
    assert r["failure"] == "step_budget" and r["reached"] == ["table"]
    d_reached = (164 - 100) * CELL
    assert r["reached_route_m"] == pytest.approx(d_reached, abs=1e-6)
    assert r["ppl"] == pytest.approx(0.5 * d_reached / r["path_length_m"]) and r["ppl"] <= 0.5
    early = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=False))
    _step_along(early, goals, range(101, 120), last_action=0)  # stops far from any target
    r = early.result()
    assert r["failure"] == "wrong_stop" and r["progress"] == 0.0 and r["ppl"] == 0.0


# --- intervals --------------------------------------------------------------------------------


def test_wilson_interval_matches_published_values_and_is_never_degenerate():
    # Wilson (1927) / Newcombe (1998) table values, 95 %
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(9, 10) == pytest.approx((0.5958, 0.9821), abs=1e-4)
    assert wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)
    mean, lo, hi = interval("success", [0.0] * 10)
    assert mean == 0.0 and hi > 0.2  # not "0.0 ± 0.0"
    assert interval("spl", [0.0] * 10)[2] == pytest.approx(0.2775, abs=1e-4)  # nor [0, 0]
    assert interval("success", [1.0] * 9 + [0.0])[2] <= 1.0


def test_bootstrap_interval_is_clipped_and_covers_the_mean():
    rng = np.random.default_rng(1)
    x = np.clip(rng.normal(0.95, 0.1, 30), 0, 1)
    lo, hi = bootstrap_interval(x)
    assert 0 <= lo < x.mean() < hi <= 1
    big = np.clip(rng.normal(0.5, 0.2, 3000), 0, 1)
    lo_b, hi_b = bootstrap_interval(big)
    assert hi_b - lo_b == pytest.approx(2 * 1.96 * big.std() / np.sqrt(3000), rel=0.1)


def test_paired_difference_separates_only_what_the_sample_supports():
    rng = np.random.default_rng(2)
    a = rng.random(200)
    assert paired_difference(a + 0.05, a)["verdict"] == "higher"  # small but consistent
    noisy = paired_difference(rng.random(10), rng.random(10))
    assert noisy["verdict"] == "not distinguishable" and noisy["lo"] < 0 < noisy["hi"]
    assert paired_difference(a, a + 0.01)["verdict"] == "lower"
    with pytest.raises(ValueError, match="differ in size"):
        paired_difference(a, a[:5])


def test_a_difference_from_one_sample_has_no_interval_and_says_so():
    """One paired sample (or one cluster) gives the difference, never a zero-width interval."""
    from mjnav.stats import cluster_group_difference, describe, resampled_difference

    one = paired_difference([0.7], [0.2])
    assert one["mean"] == pytest.approx(0.5) and one["lo"] is None and one["hi"] is None
    assert one["verdict"] == "n.d." and one["interval"] == "n.d. (needs ≥ 2 paired samples, has 1)"
    assert resampled_difference(lambda idx: idx.mean(-1), 0)["mean"] is None
    single = cluster_group_difference([1.0, 0.0], [True, False], ["h", "h"])
    assert single["n"] == 1 and single["verdict"] == "n.d."
    assert describe(0.5, None, None, 1, "seeds") == "+0.500, n.d. (needs ≥ 2 seeds, has 1)"
    assert describe(0.25, 0.1, 0.4, 5) == "+0.250 [+0.100, +0.400]"
    two = paired_difference([0.7, 0.6], [0.2, 0.3])
    assert two["lo"] is not None and two["verdict"] == "higher"


def test_group_difference_resamples_houses_not_episodes():
    rng = np.random.default_rng(3)
    houses = np.repeat(np.arange(10), 20)
    group = np.tile(np.arange(20) < 10, 10)  # half of each house's episodes
    # a consistent effect in every house: found
    success = (rng.random(200) < np.where(group, 0.8, 0.4)).astype(float)
    d = cluster_group_difference(success, group, houses)
    assert d["verdict"] == "higher" and d["n"] == 10
    # equal group sizes in every house: the weighted mean of the per-house differences
    per_house = [
        success[(houses == h) & group].mean() - success[(houses == h) & ~group].mean()
        for h in range(10)
    ]
    assert d["mean"] == pytest.approx(np.mean(per_house))
    # the group's episodes lie mostly in the two easiest houses: that is the houses, not the
    # group — a comparison across houses would call it a finding, the one within houses not
    easy = houses < 2
    success = (rng.random(200) < np.where(easy, 0.9, 0.3)).astype(float)
    in_easy = (easy & (rng.random(200) < 0.8)) | (~easy & (rng.random(200) < 0.05))
    d = cluster_group_difference(success, in_easy, houses)
    assert d["verdict"] == "not distinguishable" and abs(d["mean"]) < 0.25, d
    naive = bootstrap_interval(success[in_easy])[0] - bootstrap_interval(success[~in_easy])[1]
    assert naive > 0  # the episode-level intervals do not even overlap
    none = cluster_group_difference(success, np.ones(200, bool), houses)  # no house holds both
    assert none["mean"] is None and none["verdict"] == "n.d." and none["n"] == 0
    with pytest.raises(ValueError, match="differ in size"):
        cluster_group_difference(success, group[:5], houses)


# --- the episode format -----------------------------------------------------------------------


def test_episode_files_of_the_old_format_are_refused_with_the_fix(tmp_path):
    path = tmp_path / "old.json.gz"
    with gzip.open(path, "wt") as f:
        json.dump({"episodes": []}, f)  # version 1 had no format_version
    with pytest.raises(
        EpisodeFileError, match="format version 1.*Regenerate it with tools/generate_episodes.py"
    ):
        load_episodes(path)
    assert load_episodes(save_episodes([], tmp_path / "new.json.gz")) == []
