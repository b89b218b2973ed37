"""Goal selection (eq. 3.3) and the local planner."""

import numpy as np
import pytest

from policy.goals import (
    Candidate,
    GoalConfig,
    PolicyConfigError,
    path_score,
    select_path,
    top_k_instances,
    visiting_order,
)
from policy.planner import LocalPlanner, PlannerConfig, plan_field


def _blob(m, rc, value, radius=1):
    r, c = rc
    m[max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1] = value


def test_eq_3_3_picks_the_path_a_hand_computation_picks():
    chair, table = 0, 1
    mu = np.zeros((2, 60, 60))
    sigma = np.zeros_like(mu)
    _blob(mu[chair], (30, 35), 0.35)  # a weak chair right next to the agent
    _blob(mu[chair], (30, 55), 0.9)  # a strong chair far away, beside the table
    _blob(mu[table], (32, 57), 0.8)
    cfg = GoalConfig(alpha0=2.0, alpha1=0.1, alpha2=0.01, k=2, legs="euclidean")
    start = (30, 30)
    path = select_path(start, mu, sigma, [chair, table], cfg)
    # by hand: near chair first: 0.35 - 0.01*5 + (0.8 - 0.01*hypot(2, 22)) / 2 = 0.6896
    #          far chair then table: 0.9 - 0.01*25 + (0.8 - 0.01*hypot(2, 2)) / 2 = 1.0359
    near = 0.35 - 0.01 * 5 + (0.8 - 0.01 * np.hypot(2, 22)) / 2
    far = 0.9 - 0.01 * 25 + (0.8 - 0.01 * np.hypot(2, 2)) / 2
    assert far > near
    assert [c.cell for c in path] == [(30, 55), (32, 57)]
    assert path_score(np.array(start), path, cfg) == pytest.approx(far)


def test_uncertainty_raises_a_candidate_by_alpha1_sigma():
    mu, sigma = np.zeros((1, 20, 20)), np.zeros((1, 20, 20))
    _blob(mu[0], (5, 5), 0.5)
    _blob(mu[0], (15, 15), 0.47)
    _blob(sigma[0], (15, 15), 0.4)  # unexplored, uncertain: 0.47 + 0.1 * 0.4 > 0.5
    path = select_path((10, 10), mu, sigma, [0], GoalConfig(alpha1=0.1, alpha2=0.0, k=2))
    assert path[0].cell == (15, 15)


@pytest.mark.parametrize("legs", ["euclidean", "geodesic"])
def test_the_uncertainty_ablation_switches_what_goal_selection_scores(legs):
    """The thesis's ablation: UCB (α1 = 0.1) against the mean alone (α1 = 0) and against σ
    alone (``objective=sigma``), with either kind of leg."""
    from policy.goals import TravelMap

    mu, sigma = np.zeros((1, 40, 40)), np.zeros((1, 40, 40))
    _blob(mu[0], (10, 10), 0.5)  # sure
    _blob(mu[0], (30, 30), 0.47)  # slightly less likely, very uncertain
    _blob(sigma[0], (30, 30), 0.4)
    _blob(mu[0], (10, 30), 0.2)  # unlikely, the most uncertain of all
    _blob(sigma[0], (10, 30), 0.6)
    travel = TravelMap(np.ones((40, 40), bool), 0.1) if legs == "geodesic" else None

    def first(**kw):
        cfg = GoalConfig(alpha2=0.0, k=3, legs=legs, explore_below=0.0, **kw)
        return select_path((20, 20), mu, sigma, [0], cfg, travel)[0].cell

    assert first(alpha1=0.1) == (30, 30)  # 0.47 + 0.04 > 0.5 > 0.2 + 0.06
    assert first(alpha1=0.0) == (10, 10)  # the mean alone
    assert first(objective="sigma") == (10, 30)  # σ alone
    with pytest.raises(PolicyConfigError, match="objective='ucb2'"):
        GoalConfig(objective="ucb2").validate()
    with pytest.raises(PolicyConfigError, match="alpha1=-0.1"):
        GoalConfig(alpha1=-0.1).validate()


def test_top_k_returns_distinct_instances():
    score = np.zeros((30, 30))
    _blob(score, (10, 10), 0.9, radius=4)  # one large blob
    score[10, 10] = 0.95
    _blob(score, (25, 25), 0.6)
    _blob(score, (3, 25), 0.5)
    cands = top_k_instances(score, score, np.zeros_like(score), 0, k=2, min_score=0.1)
    # the large blob once (at its centre), then the next instance — not a second cell of the first
    assert [c.cell for c in cands] == [(10, 10), (25, 25)]


def _walled_room(h=40, w=60):
    """Free space with a wall across the middle (rows 18–21) and one door at the east end."""
    free = np.ones((h, w), bool)
    free[18:22, :] = False
    free[18:22, 50:58] = True  # the door
    return free


def test_geodesic_legs_pick_the_instance_the_wall_does_not_hide():
    from policy.goals import TravelMap

    mu, sigma = np.zeros((1, 40, 60)), np.zeros((1, 40, 60))
    _blob(mu[0], (26, 8), 0.9)  # 1.5 m away in a straight line, but behind the wall
    _blob(mu[0], (10, 30), 0.9)  # 2.3 m away on the agent's side
    start = (11, 8)
    cfg = GoalConfig(k=3, legs="euclidean")
    assert select_path(start, mu, sigma, [0], cfg)[0].cell == (26, 8)
    travel = TravelMap(_walled_room(), 0.1, space=_walled_room())
    assert select_path(start, mu, sigma, [0], GoalConfig(k=3), travel)[0].cell == (10, 30)
    # without a door the hidden instance is unreachable: dropped, not chosen
    closed = _walled_room()
    closed[18:22, :] = False
    mu2 = mu.copy()
    mu2[0, 9:12, 29:32] = 0
    assert (
        select_path(start, mu2, sigma, [0], GoalConfig(k=3), TravelMap(closed, 0.1, space=closed))
        == []
    )


def test_ties_break_by_distance():
    from policy.goals import TravelMap

    mu, sigma = np.zeros((1, 40, 60)), np.zeros((1, 40, 60))
    for c in (5, 20, 35, 50):  # four equal instances in a row; raster order puts (5, 5) first
        _blob(mu[0], (5, c), 1.0)
    _blob(mu[0], (30, 50), 1.0)  # the nearest, last in raster order
    start = (30, 40)
    travel = TravelMap(np.ones((40, 60), bool), 0.1)
    path = select_path(start, mu, sigma, [0], GoalConfig(k=1, alpha2=0.0), travel)
    assert path[0].cell == (30, 50)
    # top-k of three keeps the three nearest, not the first three in raster order
    from policy.goals import geodesic_paths, instances

    cands = instances(mu[0], mu[0], sigma[0], 0, 0.0, 0.5)
    kept = {p[2][0].cell for p in geodesic_paths(start, [cands], travel, GoalConfig(k=3))}
    assert kept == {(30, 50), (5, 35), (5, 50)}
    # thesis ranking: raster order among equals
    assert select_path(start, mu, sigma, [0], GoalConfig(k=1, legs="euclidean"))[0].cell == (5, 5)


def test_two_target_paths_take_the_walkable_order():
    from policy.goals import TravelMap

    a, b = 0, 1
    mu, sigma = np.zeros((2, 40, 60)), np.zeros((2, 40, 60))
    _blob(mu[a], (26, 10), 1.0)  # straight below the agent, behind the wall
    _blob(mu[b], (10, 54), 1.0)  # east, by the door
    start = (10, 10)
    travel = TravelMap(_walled_room(), 0.1, space=_walled_room())
    path = select_path(start, mu, sigma, [a, b], GoalConfig(alpha2=0.0), travel)
    # on foot b comes first (the door is on the way); in straight lines a is nearer
    assert [c.category for c in path] == [b, a]
    straight = select_path(start, mu, sigma, [a, b], GoalConfig(alpha2=0.0, legs="euclidean"))
    assert [c.category for c in straight] == [a, b]


def test_hysteresis_keeps_the_instance_being_approached():
    from policy.goals import TravelMap

    mu, sigma = np.zeros((1, 40, 60)), np.zeros((1, 40, 60))
    _blob(mu[0], (20, 30), 0.80)
    _blob(mu[0], (20, 10), 0.82)
    travel = TravelMap(np.ones((40, 60), bool), 0.1)
    start = (20, 20)
    cfg = GoalConfig(alpha2=0.0, switch_margin=0.1, relative_score=0.0)
    fresh = select_path(start, mu, sigma, [0], cfg, travel)
    assert fresh[0].cell == (20, 10)  # the better one, with nothing to keep
    kept = select_path(start, mu, sigma, [0], cfg, travel, current=[Candidate(0, (20, 30), 0.8, 0)])
    assert kept[0].cell == (20, 30)  # 0.02 better is not enough to switch
    mu[0, 19:22, 9:12] = 0.95
    switched = select_path(start, mu, sigma, [0], cfg, travel, current=kept)
    assert switched[0].cell == (20, 10)  # 0.15 better is


def _random_maps(seed):
    """Seeded maps for the thesis-policy regression (tests/data/thesis_policy_choices.json was
    recorded with mjnav's goal selection and own stop before the geodesic stack)."""
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    C, H, W = 6, 60, 80
    mu = ndimage.gaussian_filter(rng.random((C, H, W)), (0, 3, 3))
    mu = mu / mu.sum(0, keepdims=True)
    sigma = rng.uniform(0, 0.2, (C, H, W))
    for c in range(C):
        for _ in range(rng.integers(1, 4)):
            r, cc = rng.integers(3, H - 3), rng.integers(3, W - 3)
            mu[c, r - 2 : r + 3, cc - 2 : cc + 3] = rng.uniform(0.5, 1.0)
    free = rng.random((H, W)) > 0.1
    start = (int(rng.integers(0, H)), int(rng.integers(0, W)))
    targets = [int(t) for t in rng.choice(C, size=int(rng.integers(1, 4)), replace=False)]
    return mu, sigma, free, start, targets


def test_the_thesis_policy_reproduces_the_earlier_choices():
    import json
    from pathlib import Path

    from policy.agent import AgentConfig, GridFrame, MapView, MultiObjectAgent, StopConfig
    from policy.goals import select_greedy

    recorded = json.loads(
        (Path(__file__).parent / "data" / "thesis_policy_choices.json").read_text()
    )
    cfg = GoalConfig(k=3, legs="euclidean")
    agent_cfg = AgentConfig(goals=cfg, stop=StopConfig(rule="thesis"))
    for rec in recorded:
        mu, sigma, free, start, targets = _random_maps(rec["seed"])
        assert [list(start), targets] == [rec["start"], rec["targets"]]
        path = select_path(start, mu, sigma, targets, cfg)
        assert [[c.category, list(c.cell)] for c in path] == rec["path"]
        greedy = select_greedy(start, mu, sigma, targets, cfg)
        assert [[c.category, list(c.cell)] for c in greedy] == rec["greedy"]
        frame = GridFrame(np.zeros(2), 0.1, mu.shape[1:])
        agent = MultiObjectAgent(targets, frame, free, frame, agent_cfg)
        rng = np.random.default_rng(1000 + rec["seed"])
        stops = []
        for _ in range(10):
            pose = np.array([rng.uniform(0, 8), rng.uniform(0, 6), 0.0])
            stops.append(agent.should_stop(pose, MapView(mu, None)))
        assert stops == rec["stops"]
    assert sum(sum(r["stops"]) for r in recorded) > 20  # the recording has stops to reproduce


def test_visiting_order_is_the_shortest_straight_line_tour():
    a, b = Candidate(0, (0, 10), 1, 0), Candidate(1, (0, 2), 1, 0)
    assert [c.cell for c in visiting_order(np.array([0, 0]), [a, b])] == [(0, 2), (0, 10)]


def test_bad_parameters_are_named():
    with pytest.raises(PolicyConfigError, match="alpha0=1.0 must be > 1"):
        GoalConfig(alpha0=1.0).validate()
    with pytest.raises(PolicyConfigError, match="k=0"):
        GoalConfig(k=0).validate()


def test_the_planner_reaches_a_goal_around_an_obstacle_in_a_real_scene(bundle):
    from mjnav.sim.agent import AgentConfig
    from mjnav.sim.world import World

    # the bundle's navigation grid: where the agent's centre fits (already inflated by its radius)
    free, spec = bundle.navigation, bundle.nav_spec
    cfg = PlannerConfig(cell_m=spec.cell_m, agent_radius_m=0.0)
    world = World(bundle, 1, AgentConfig())
    rng = np.random.default_rng(0)
    cells = np.argwhere(bundle.navigation)
    for _ in range(50):  # a start and goal 3–6 m apart whose straight line crosses an obstacle
        s = bundle.nav_spec.to_world(cells[rng.integers(len(cells))])
        g = bundle.nav_spec.to_world(cells[rng.integers(len(cells))])
        rc = spec.to_cell(np.linspace(s, g, 120))
        if 3 < np.linalg.norm(g - s) < 6 and not free[rc[:, 0], rc[:, 1]].all():
            goal = tuple(int(v) for v in spec.to_cell(g))
            field = plan_field(free, goal, cfg)
            start_cell = tuple(int(v) for v in spec.to_cell(s))
            if np.isfinite(field[start_cell]):
                break
    else:
        pytest.skip("no start/goal pair around an obstacle in this house")
    world.set_pose(0, s[0], s[1], 0.0)
    planner = LocalPlanner(cfg)
    planner.set_goal(free, goal)
    collided = False
    for _ in range(400):
        x, y, yaw = world.poses[0]
        if np.linalg.norm(np.array([x, y]) - g) < 0.35:
            break
        action = planner.act(tuple(int(v) for v in spec.to_cell(np.array([x, y]))), yaw, collided)
        assert action is not None
        collided = bool(world.step_actions(np.array([action])).collided[0])
    assert np.linalg.norm(world.poses[0, :2] - g) < 0.35


def test_the_frontier_chosen_is_one_the_agent_can_get_to():
    from policy.goals import select_frontier
    from policy.planner import reachable_from

    free = np.ones((40, 60), bool)
    free[:, 30] = False  # a wall from edge to edge: the left half is out of reach
    unknown = np.zeros_like(free)
    unknown[15:25, 20:26] = True  # behind the wall, 14 cells away
    unknown[15:25, 58:] = True  # on the agent's side, 17 cells away
    start = (20, 40)
    assert select_frontier(start, free & ~unknown, unknown)[1] == 26  # the nearest
    reach = reachable_from(free, start, PlannerConfig())
    assert select_frontier(start, free & ~unknown, unknown, reachable=reach)[1] == 57


def _corridor():
    free = np.zeros((40, 60), bool)
    free[12:28, :] = True  # a corridor 1.6 m wide
    return free


def test_the_planner_says_no_path_when_collisions_sealed_the_agent_in():
    free = _corridor()
    planner = LocalPlanner(PlannerConfig())
    planner.set_goal(free, (20, 50))
    assert planner.act((20, 10), 0.0, collided=False) is not None
    planner.blocked_on(free.shape)[12:28, 30] = True  # bumps blocked the corridor across
    planner.update_map(free)
    # cells beyond the block lie within the look-ahead: no way to them all the same
    assert np.isfinite(planner.field[20, 31]) and not np.isfinite(planner.field[20, 28])
    assert planner.act((20, 28), 0.0, collided=False) is None


def test_an_agent_sealed_in_by_its_own_collision_marks_forgets_them():
    from policy.agent import FRONTIER, AgentConfig, GridFrame, MapView, MultiObjectAgent

    free = _corridor()
    frame = GridFrame(np.zeros(2), 0.1, free.shape)
    unknown = np.zeros_like(free)
    unknown[:, 56:] = True  # the corridor's far end is unexplored
    mu = np.full((2, *free.shape), 0.01)  # nothing worth heading for: explore
    view = MapView(mu, np.zeros_like(mu), unknown=unknown)
    agent = MultiObjectAgent([1], frame, free, frame, AgentConfig())
    pose = np.array([1.05, 2.05, 0.0])  # cell (20, 10)
    agent.act(pose, view, collided=False, own_stop=False)
    assert agent.path[0].category == FRONTIER
    agent.planner.blocked_on(free.shape)[12:28, 30] = True  # bumps blocked the corridor across
    agent.path = []  # plan anew
    agent.act(pose, view, collided=False, own_stop=False)
    assert agent.path and agent.path[0].category == FRONTIER and agent.path[0].cell[1] >= 50
    assert not agent.planner.blocked.any()
    assert np.isfinite(agent.planner.field[20, 10])


def test_with_the_ground_truth_map_and_oracle_stop_the_agent_succeeds_on_easy_episodes(bundle):
    from mjnav.categories import CATEGORY_ID, NUM_CATEGORIES
    from mjnav.sim.agent import AgentConfig as SimAgentConfig
    from mjnav.sim.world import World
    from mjnav.task.generate import EpisodesConfig, scene_episodes
    from mjnav.task.goals import SceneGoals
    from mjnav.task.tracker import EpisodeTracker, TaskConfig
    from policy.agent import AgentConfig, GridFrame, MapView, MultiObjectAgent

    goals = SceneGoals.from_bundle(bundle)
    episodes, _ = scene_episodes(
        goals, EpisodesConfig(episodes_per_scene=30), np.random.default_rng(0)
    )
    easy = sorted(episodes, key=lambda e: e.info["geodesic_distance"])[:4]
    mu = np.eye(NUM_CATEGORIES)[bundle.semantic].transpose(2, 0, 1)  # the oracle map
    sigma = np.zeros_like(mu)
    sem, nav = bundle.sem_spec, bundle.nav_spec
    world = World(bundle, 1, SimAgentConfig())
    successes = 0
    for ep in easy:
        world.set_pose(0, ep.start_position[0], ep.start_position[1], ep.start_yaw)
        tracker = EpisodeTracker(ep, goals, TaskConfig(oracle_stop=True))
        agent = MultiObjectAgent(
            [CATEGORY_ID[c] for c in ep.object_categories],
            GridFrame(sem.origin, sem.cell_m, sem.shape),
            bundle.navigation,
            GridFrame(nav.origin, nav.cell_m, nav.shape),
            AgentConfig(planner=PlannerConfig(cell_m=nav.cell_m, agent_radius_m=0.0)),
        )
        collided = False
        while not tracker.done:
            pose = world.poses[0]
            action = agent.act(pose, MapView(mu, sigma), collided, own_stop=False)
            collided = bool(world.step_actions(np.array([action])).collided[0])
            before = set(tracker.reached)
            tracker.step(action, world.poses[0])
            for c in set(tracker.reached) - before:
                agent.target_reached(CATEGORY_ID[c])
        result = tracker.result()
        successes += int(result["success"])
        assert result["path_length_m"] >= result["geodesic_distance_m"] - 0.3
    assert successes >= 3


def test_greedy_baseline_takes_the_single_best_target():
    from policy.goals import select_greedy

    mu, sigma = np.zeros((2, 40, 40)), np.zeros((2, 40, 40))
    _blob(mu[0], (20, 25), 0.5)  # class 0: near, weaker
    _blob(mu[1], (20, 38), 0.9)  # class 1: far, strong
    path = select_greedy((20, 20), mu, sigma, [0, 1], GoalConfig(alpha2=0.01))
    assert len(path) == 1 and path[0].category == 1  # 0.9 − 0.18 > 0.5 − 0.05
    path = select_greedy((20, 20), mu, sigma, [0, 1], GoalConfig(alpha2=0.05))
    assert path[0].category == 0  # with a stronger distance penalty the near one wins


def test_frontier_baseline_goes_to_the_nearest_edge_of_the_known():
    from policy.goals import frontier_cells, select_frontier

    free = np.zeros((30, 30), dtype=bool)
    free[10:20, 5:25] = True  # a known free room
    unknown = ~free
    unknown[:, :5] = False  # a wall on the west: known, not free
    cells = frontier_cells(free, unknown)
    assert len(cells) and all(free[r, c] for r, c in cells)
    goal = select_frontier((15, 8), free, unknown)
    assert goal is not None and free[goal] and np.linalg.norm(np.subtract(goal, (15, 8))) >= 10
    assert select_frontier((15, 8), free, np.zeros_like(free)) is None
    # facing east (+col) the agent prefers a frontier ahead to an equally near one behind it
    free2 = np.zeros((40, 40), dtype=bool)
    free2[18:23, 5:36] = True  # a corridor open at both ends
    unknown2 = ~free2
    ahead = select_frontier((20, 20), free2, unknown2, yaw=0.0)
    behind = select_frontier((20, 20), free2, unknown2, yaw=np.pi)
    assert ahead[1] > 20 and behind[1] < 20


def test_agent_strategy_is_checked():
    from policy.agent import AgentConfig, GridFrame, MultiObjectAgent

    frame = GridFrame(np.zeros(2), 0.1, (10, 10))
    with pytest.raises(PolicyConfigError, match="strategy='random'"):
        MultiObjectAgent([1], frame, np.ones((10, 10), bool), frame, AgentConfig(strategy="random"))


def test_goal_region_is_near_the_object_around_walls_not_through_them():
    from policy.planner import goal_region

    free = np.ones((40, 40), bool)
    free[:, 20] = False  # a wall…
    free[:4, 20] = True  # …with a door at the top
    target = np.zeros_like(free)
    target[30, 22] = True  # an object just right of the wall
    cfg = PlannerConfig(cell_m=0.1, agent_radius_m=0.0, comfort_m=0.0)
    region = goal_region(free, (30, 5), target, 0.7, cfg)
    cols = np.argwhere(region)[:, 1]
    assert region.any() and cols.min() > 20  # only the object's side, reached through the door
    assert region[30, 23] and not region[30, 18]


def test_an_unsure_map_still_gives_its_most_likely_places():
    from policy.goals import top_k_instances

    score = np.full((30, 30), 0.001)
    score[5:8, 5:8] = 0.02  # the best place, though far below any absolute threshold
    score[20:22, 20:22] = 0.012
    cands = top_k_instances(
        score, score, np.zeros_like(score), 3, k=3, min_score=0.0, relative_score=0.5
    )
    assert [c.cell for c in cands] == [(6, 6), (20, 20)] or [c.cell for c in cands][0] == (6, 6)
    assert len(cands) == 2  # the 0.001 background is not an instance
    assert (
        top_k_instances(np.zeros((5, 5)), np.zeros((5, 5)), np.zeros((5, 5)), 3, 3, 0.0, 0.5) == []
    )


def test_a_predicted_wall_across_an_observed_free_door_does_not_block_the_plan():
    from policy.agent import AgentConfig, GridFrame, MapView, MultiObjectAgent

    h, w = 40, 60
    frame = GridFrame(np.zeros(2), 0.1, (h, w))
    obstacles = np.zeros((h, w), bool)
    obstacles[18:22, :] = True
    obstacles[18:22, 25:35] = False  # the door, observed open
    unknown = np.zeros((h, w), bool)
    unknown[25:, :] = True  # beyond the door: not seen yet
    occupancy = np.zeros((h, w))
    occupancy[18:22, :] = 0.95  # the ensemble predicts a wall across the door
    mu = np.zeros((2, h, w))
    _blob(mu[1], (32, 30), 0.9)  # the target, beyond the door
    view = MapView(mu, np.zeros_like(mu), occupancy=occupancy, obstacles=obstacles, unknown=unknown)
    pose = np.array([3.0, 0.8, np.pi / 2])  # below the wall, facing +y (the door's way)
    agent = MultiObjectAgent([1], frame, np.ones((h, w), bool), frame, AgentConfig())
    action = agent.act(pose, view, collided=False, own_stop=False)
    assert agent.failure is None and agent.path and agent.path[0].category == 1
    assert np.isfinite(agent.planner.field[frame.cell(pose)])
    assert action in (1, 2, 3)
    # today's rule (predicted occupancy blocks) closes the door: no path
    old = AgentConfig()
    old.planner.map = "predicted"
    agent = MultiObjectAgent([1], frame, np.ones((h, w), bool), frame, old)
    agent.act(pose, view, collided=False, own_stop=False)
    # the target behind it is unreachable there: the agent explores a frontier instead
    assert not agent.path or agent.path[0].category != 1


def _seen_target(distance_m: float):
    """A map where the agent (at x = 1 m, y = 2 m) has seen 1.5 × the shipped segmenter's stop
    rule's points of class 1 at ``distance_m`` ahead, with μ agreeing."""
    from policy.agent import AgentConfig, GridFrame, MapView, MultiObjectAgent, StopConfig
    from policy.stop_calibration import stop_for

    stop, _ = stop_for(StopConfig(), "learned", "weights/segmenter_paths.pt")

    h, w = 40, 60
    frame = GridFrame(np.zeros(2), 0.1, (h, w))
    labels = np.zeros((3, h, w), np.int32)
    col = int((1.0 + distance_m) / 0.1)
    # on the object's surface (4 cells)
    labels[1, 19:21, col : col + 2] = int(np.ceil(1.5 * stop.min_points / 4))
    mu = np.full((3, h, w), 1 / 3)
    mu[1, 19:21, col : col + 2] = 0.4
    obstacles = labels.sum(0) > 0
    view = MapView(
        mu,
        None,
        occupancy=np.zeros((h, w)),
        obstacles=obstacles,
        unknown=np.zeros((h, w), bool),
        labels=labels,
    )
    agent = MultiObjectAgent([1], frame, np.ones((h, w), bool), frame, AgentConfig(stop=stop))
    return agent, view, np.array([1.0, 2.0, 0.0])


def test_the_stop_rule_fires_on_a_target_seen_within_a_metre_not_at_three():
    agent, view, pose = _seen_target(0.6)
    assert agent.should_stop(pose, view)
    agent, view, pose = _seen_target(3.0)
    assert not agent.should_stop(pose, view)
    # a target class the agent is not looking for does not stop it
    agent, view, pose = _seen_target(0.6)
    agent.remaining = [2]
    assert not agent.should_stop(pose, view)
    # the thesis's rule needs μ ≥ 0.75: the same evidence does not stop it
    from policy.agent import StopConfig

    agent, view, pose = _seen_target(0.6)
    agent.cfg.stop = StopConfig(rule="thesis")
    assert not agent.should_stop(pose, view)
    view.mu[1, 19:21, 16:18] = 0.8
    assert agent.should_stop(pose, view)


def test_on_the_true_map_the_own_stop_fires_beside_the_target_not_through_a_wall():
    """The oracle's map: μ is 1 only on the object's own cells, which are obstacles of the
    free-space map; the agent beside it stops (before, only cells reachable through free
    space were looked at, so no target ever counted and every own-stop run ran out of steps)."""
    from policy.agent import AgentConfig, GridFrame, MapView, MultiObjectAgent

    h, w = 40, 60
    frame = GridFrame(np.zeros(2), 0.1, (h, w))
    mu = np.zeros((3, h, w))
    mu[0] = 1.0
    mu[:, 18:22, 15:19] = 0.0
    mu[1, 18:22, 15:19] = 1.0  # the object, 0.5 m ahead of the agent at x = 1 m
    free = mu[1] == 0
    agent = MultiObjectAgent([1], frame, free, frame, AgentConfig())
    agent.map_free = free
    pose = np.array([1.0, 2.0, 0.0])
    assert agent.should_stop(pose, MapView(mu, None))
    wall = free.copy()
    wall[:, 12] = False  # a wall between: 0.5 m in a straight line, far around it
    agent = MultiObjectAgent([1], frame, wall, frame, AgentConfig())
    agent.map_free = wall
    assert not agent.should_stop(pose, MapView(mu, None))
    agent.map_free = free
    agent.remaining = [2]  # not what it looks for
    assert not agent.should_stop(pose, MapView(mu, None))


def test_stop_thresholds_come_from_the_calibration_beside_the_segmenter(tmp_path):
    from policy.agent import PolicyConfigError, StopConfig
    from policy.stop_calibration import calibration_path, stop_for, write_calibration

    seg = tmp_path / "seg.pt"
    assert calibration_path("learned", seg) == tmp_path / "seg.stop.json"
    assert calibration_path("gt", seg).name == "gt_labels.stop.json"
    # no calibration: the error names the file and both ways out; nothing is guessed
    with pytest.raises(PolicyConfigError, match=r"seg\.stop\.json does not exist.*write=true"):
        stop_for(StopConfig(), "learned", seg)
    # an unset rule cannot be applied either
    with pytest.raises(PolicyConfigError, match="min_points, min_share, min_mu unset"):
        StopConfig().passes(np.ones(1), np.ones(1), np.ones(1))
    write_calibration(
        calibration_path("learned", seg),
        {"min_points": 123, "min_share": 0.25, "min_mu": 0.1, "precision": 0.9},
        {"data": "x.h5"},
    )
    stop, source = stop_for(StopConfig(), "learned", seg)
    assert (stop.min_points, stop.min_share, stop.min_mu) == (123, 0.25, 0.1)
    assert source == tmp_path / "seg.stop.json" and stop.distance_m == StopConfig().distance_m
    # a threshold the caller set wins; the rest come from the file
    stop, _ = stop_for(StopConfig(min_share=0.5), "learned", seg)
    assert (stop.min_points, stop.min_share) == (123, 0.5)
    # all set: the file is not read
    full = StopConfig(min_points=1, min_share=0.0, min_mu=0.0)
    assert stop_for(full, "learned", tmp_path / "other.pt") == (full, None)
    # a broken file says so
    (tmp_path / "bad.stop.json").write_text('{"min_points": 5}')
    with pytest.raises(PolicyConfigError, match="bad.stop.json: not a stop calibration"):
        stop_for(StopConfig(), "learned", tmp_path / "bad.pt")
    # the shipped segmenters carry theirs, the evaluation's default among them
    from policy.evaluation import EvaluationConfig

    default = EvaluationConfig().segmenter
    for shipped in {default, "weights/segmenter_paths.pt", "weights/segmenter.pt"}:
        assert not stop_for(StopConfig(), "learned", shipped)[0].unset()


def test_a_confidence_gated_segmenter_has_its_own_stop_calibration(tmp_path):
    from policy.agent import PolicyConfigError, StopConfig
    from policy.stop_calibration import calibration_path, stop_for, write_calibration

    seg = tmp_path / "seg.pt"
    gated = calibration_path("learned", seg, 0.9)
    assert gated == tmp_path / "seg.conf0.9.stop.json"
    assert calibration_path("learned", seg, 0.0) == tmp_path / "seg.stop.json"
    assert calibration_path("gt", seg, 0.9).name == "gt_labels.stop.json"  # no segmenter
    # the ungated calibration is not taken for gated labels: the error says how to make it
    write_calibration(
        calibration_path("learned", seg), {"min_points": 800, "min_share": 0.3, "min_mu": 0.0}, {}
    )
    with pytest.raises(
        PolicyConfigError,
        match=r"conf0\.9\.stop\.json does not exist.*"
        r"segmenter_min_confidence=0\.9",
    ):
        stop_for(StopConfig(), "learned", seg, min_confidence=0.9)
    write_calibration(gated, {"min_points": 1, "min_share": 0.2, "min_mu": 0.0}, {})
    stop, source = stop_for(StopConfig(), "learned", seg, min_confidence=0.9)
    assert (stop.min_points, stop.min_share, source) == (1, 0.2, gated)
    assert stop_for(StopConfig(), "learned", seg)[0].min_points == 800


def test_observation_counts_put_points_in_their_world_cells():
    import torch

    from mapping.evidence import ObservationCounts
    from mapping.projection import ProjectionConfig

    cfg = ProjectionConfig(num_classes=4)
    counts = ObservationCounts((30, 30), (0.0, 0.0), cfg)
    # agent at (1.05, 1) facing +y: a point 1 m ahead at chair height (class 2), one on the floor
    # 0.5 m ahead (class 1: floor points count as free space, not as labels)
    pts = torch.tensor([[1.05, 0.0, 0.5 - cfg.camera_height_m], [0.55, 0.0, -cfg.camera_height_m]])
    counts.add(pts, torch.tensor([2, 1]), torch.tensor([1.05, 1.0, np.pi / 2]))
    obstacles, observed = counts.obstacles().numpy(), counts.observed().numpy()
    assert obstacles[20, 10] and obstacles.sum() == 1  # world (1.05, 2.05): row 20, col 10
    assert observed[15, 10] and not obstacles[15, 10] and observed.sum() == 2
    labels = counts.label_counts().numpy()
    assert labels[2, 20, 10] == 1 and labels.sum() == 1
    # points beyond the range are not counted
    far = ObservationCounts((30, 30), (0.0, 0.0), cfg, max_range_m=0.8)
    far.add(pts, torch.tensor([2, 1]), torch.tensor([1.05, 1.0, np.pi / 2]))
    assert far.observed().numpy().sum() == 1 and not far.obstacles().numpy().any()


def test_observed_labels_revise_a_prediction_sure_of_something_else():
    import torch

    from mapping.evidence import ObservationCounts, with_observed_labels
    from mapping.projection import ProjectionConfig

    cfg = ProjectionConfig(num_classes=4)
    counts = ObservationCounts((30, 30), (0.0, 0.0), cfg)
    pose = torch.tensor([1.05, 1.0, np.pi / 2])
    # 30 points of class 2 in cell (20, 10), 2 of class 3 in cell (20, 12), floor at (15, 10)
    above = 0.5 - cfg.camera_height_m
    pts = (
        [[1.05, 0.0, above]] * 30 + [[1.05, -0.2, above]] * 2 + [[0.55, 0.0, -cfg.camera_height_m]]
    )
    labels = [2] * 30 + [3] * 2 + [1]
    counts.add(torch.tensor(pts), torch.tensor(labels), pose)
    mu = torch.full((4, 30, 30), 1e-12)
    mu[0] = 1.0 - 3e-12  # the fused prediction: class 0 everywhere, all but certain
    out = with_observed_labels(mu, counts, prediction_points=10.0)
    assert out[2, 20, 10] == pytest.approx(30 / 40) and out[0, 20, 10] == pytest.approx(10 / 40)
    # two points: the prediction keeps most of its say
    assert out[3, 20, 12] == pytest.approx(2 / 12) and out[0, 20, 12] == pytest.approx(10 / 12)
    assert torch.allclose(out.sum(0), torch.ones(30, 30))
    # floor points and unobserved cells: the prediction, untouched (and the input not changed)
    assert torch.equal(out[:, 15, 10], mu[:, 15, 10]) and torch.equal(out[:, 0, 0], mu[:, 0, 0])
    assert mu[2, 20, 10] == 1e-12
    with pytest.raises(ValueError, match="prediction_points"):
        with_observed_labels(mu, counts, -1.0)
    with pytest.raises(ValueError, match="does not match"):
        with_observed_labels(mu[:3], counts, 10.0)


def test_stop_calibration_finds_the_thresholds_that_separate_the_classes():
    from policy.stop_calibration import CalibrationConfig, calibrate

    rng = np.random.default_rng(0)
    truth = rng.random(400) < 0.2
    points = np.where(truth, rng.integers(25, 200, 400), rng.integers(0, 16, 400))
    share = np.where(truth, rng.uniform(0.3, 1.0, 400), rng.uniform(0.0, 0.6, 400))
    mu = rng.uniform(0, 1, 400)
    stats = np.stack([points, share, mu], 1).astype(float)
    out = calibrate(stats, truth, CalibrationConfig())
    best = out["best"]
    assert best["precision"] == 1.0 and best["recall"] == 1.0
    assert best["min_points"] == 20  # the one grid value between the two sides
    assert out["positives"] == int(truth.sum()) and out["pairs"] == 400
    # the thesis rule ignores the points: μ is noise here
    assert out["thesis_rule"]["f_beta"] < 0.6


def test_stop_calibration_with_a_precision_floor_takes_the_highest_recall_above_it():
    from policy.agent import PolicyConfigError
    from policy.stop_calibration import CalibrationConfig, calibrate

    rng = np.random.default_rng(1)
    truth = rng.random(2000) < 0.2
    # negatives overlap the positives: a third of them see 20–300 points of the class, much of
    # what was seen there (a segmenter's mistakes)
    over = rng.random(2000) < 0.3
    points = np.where(
        truth,
        rng.integers(25, 2000, 2000),
        np.where(over, rng.integers(20, 300, 2000), rng.integers(0, 16, 2000)),
    )
    share = np.where(truth | over, rng.uniform(0.2, 1.0, 2000), rng.uniform(0.0, 0.5, 2000))
    stats = np.stack([points, share, np.zeros(2000)], 1).astype(float)
    loose = calibrate(stats, truth, CalibrationConfig(beta=2.0))  # recall weighs more
    cfg = CalibrationConfig(beta=2.0, min_precision=0.95)
    out = calibrate(stats, truth, cfg)
    c = out["chosen"]
    assert loose["chosen"] == loose["best"] and loose["best"]["precision"] < 0.95
    assert c["precision"] >= 0.95 and c["recall"] > 0.5
    assert c["min_points"] > loose["best"]["min_points"]
    assert all(g["recall"] <= c["recall"] for g in out["grid"] if g["precision"] >= 0.95)
    assert "precision >= 0.95" in out["chosen_by"]
    # of thresholds that fire on the same windows, the one asking the most evidence
    same = [
        g for g in out["grid"] if (g["recall"], g["precision"]) == (c["recall"], c["precision"])
    ]
    assert c["min_points"] == max(g["min_points"] for g in same)
    clear = np.array([[100, 1.0, 0.0], [100, 1.0, 0.0], [0, 0.0, 0.0], [0, 0.0, 0.0]])
    tied = calibrate(clear, np.array([True, True, False, False]), cfg)["chosen"]
    assert (tied["min_points"], tied["min_share"], tied["recall"]) == (100, 0.5, 1.0)
    with pytest.raises(PolicyConfigError, match="no threshold of the grid reaches precision"):
        calibrate(
            stats, truth, CalibrationConfig(min_precision=0.95, min_points=[1], min_share=[0.0])
        )


def test_an_instance_reached_without_the_task_registering_it_is_left_out():
    from policy.agent import AgentConfig, GridFrame, MapView, MultiObjectAgent

    h, w = 40, 60
    frame = GridFrame(np.zeros(2), 0.1, (h, w))
    mu = np.zeros((2, h, w))
    _blob(mu[1], (20, 14), 1.0)  # right beside the agent: the map's nearest chair
    _blob(mu[1], (20, 50), 1.0)  # another one, 4 m away
    view = MapView(mu, np.zeros_like(mu))
    agent = MultiObjectAgent([1], frame, np.ones((h, w), bool), frame, AgentConfig())
    pose = np.array([1.05, 2.05, 0.0])  # cell (20, 10): 0.4 m from the first chair
    agent.act(pose, view, collided=False, own_stop=False)
    assert agent.path[0].cell == (20, 14)
    for _ in range(3):  # standing by it, and the task does not register it
        agent.act(pose, view, collided=False, own_stop=False)
    assert len(agent.excluded) == 1 and agent.excluded[0].cell == (20, 14)
    agent.act(pose, view, collided=False, own_stop=False)
    assert agent.path[0].cell == (20, 50)


def test_an_instance_passed_is_revisited_only_when_no_frontier_is_left():
    """The only instance the map has, reached without the task registering it (a segmenter's
    false positive): the agent explores rather than turning back to it, which would loop
    between it and its exclusion; with the house explored it looks at it again."""
    from policy.agent import FRONTIER, AgentConfig, GridFrame, MapView, MultiObjectAgent

    h, w = 40, 60
    frame = GridFrame(np.zeros(2), 0.1, (h, w))
    mu = np.zeros((2, h, w))
    _blob(mu[1], (20, 14), 1.0)
    pose = np.array([1.05, 2.05, 0.0])
    for unexplored, expected in ((slice(50, 60), FRONTIER), (slice(0, 0), 1)):
        unknown = np.zeros((h, w), bool)
        unknown[:, unexplored] = True
        view = MapView(mu, np.zeros_like(mu), unknown=unknown)
        agent = MultiObjectAgent([1], frame, np.ones((h, w), bool), frame, AgentConfig())
        agent.act(pose, view, collided=False, own_stop=False)
        assert agent.path[0].cell == (20, 14)
        for _ in range(4):  # standing by it, and the task does not register it
            agent.act(pose, view, collided=False, own_stop=False)
        assert agent.path and agent.path[0].category == expected
        if expected == FRONTIER:
            assert agent.path[0].cell[1] >= 45 and len(agent.excluded) == 1


def test_recent_label_counts_keep_only_the_latest_frames():
    import torch

    from mapping.evidence import ObservationCounts
    from mapping.projection import ProjectionConfig

    cfg = ProjectionConfig(num_classes=4)
    counts = ObservationCounts((30, 30), (0.0, 0.0), cfg, recent=2)
    pose = torch.tensor([1.05, 1.0, np.pi / 2])
    point = torch.tensor([[1.05, 0.0, 0.5 - cfg.camera_height_m]])
    for label in (1, 2, 3):  # three frames, each seeing the same cell as another class
        counts.add(point, torch.tensor([label]), pose)
    episode, recent = counts.label_counts().numpy(), counts.label_counts(recent=True).numpy()
    assert episode[1:, 20, 10].tolist() == [1, 1, 1]
    assert recent[1:, 20, 10].tolist() == [0, 1, 1]  # the first frame has dropped out
