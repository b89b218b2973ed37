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
    cfg = GoalConfig(alpha0=2.0, alpha1=0.1, alpha2=0.01, k=2)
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


def test_top_k_returns_distinct_instances():
    score = np.zeros((30, 30))
    _blob(score, (10, 10), 0.9, radius=4)  # one large blob
    score[10, 10] = 0.95
    _blob(score, (25, 25), 0.6)
    _blob(score, (3, 25), 0.5)
    cands = top_k_instances(score, score, np.zeros_like(score), 0, k=2, min_score=0.1)
    # the large blob once (at its centre), then the next instance — not a second cell of the first
    assert [c.cell for c in cands] == [(10, 10), (25, 25)]


def test_untraversable_candidates_are_dropped():
    mu, sigma = np.zeros((1, 30, 30)), np.zeros((1, 30, 30))
    _blob(mu[0], (5, 25), 0.9)  # the best, but behind a wall
    _blob(mu[0], (25, 25), 0.5)
    cfg = GoalConfig(k=2, alpha2=0.0)
    assert select_path((15, 5), mu, sigma, [0], cfg)[0].cell == (5, 25)
    blocked = lambda a, b: b != (5, 25)  # noqa: E731
    assert select_path((15, 5), mu, sigma, [0], cfg, traversable=blocked)[0].cell == (25, 25)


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


def test_with_the_ground_truth_map_and_oracle_stop_the_agent_succeeds_on_easy_episodes(bundle):
    from mjnav.categories import CATEGORY_ID, NUM_CATEGORIES
    from mjnav.sim.agent import AgentConfig as SimAgentConfig
    from mjnav.sim.world import World
    from mjnav.task.generate import EpisodesConfig, scene_episodes
    from mjnav.task.goals import SceneGoals
    from mjnav.task.tracker import EpisodeTracker, TaskConfig
    from policy.agent import AgentConfig, GridFrame, MultiObjectAgent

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
            action = agent.act(pose, mu, sigma, collided, own_stop=False)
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
