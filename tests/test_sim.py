"""The simulator against real physics and the real renderer."""

import mujoco
import numpy as np
import pytest
from conftest import open_spot
from scipy import ndimage

from mjnav.camera import optical_to_world, pixel_rays
from mjnav.errors import BundleError, ConfigError
from mjnav.geometry import MOVE_FORWARD, TURN_LEFT, TURN_RIGHT, wrap_angle
from mjnav.scene.bundle import VISUAL_GROUP
from mjnav.sim.agent import AgentConfig
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavEnv, MjNavVectorEnv, WorkerError
from mjnav.sim.world import World


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.4])
def test_forward_moves_a_quarter_metre_and_turns_ten_degrees_on_open_floor(bundle, heading):
    world = World(bundle, 1, AgentConfig())
    x, y = open_spot(bundle)
    world.set_pose(0, x - 0.3 * np.cos(heading), y - 0.3 * np.sin(heading), heading)
    for action, dist, dyaw in (
        (MOVE_FORWARD, 0.25, 0),
        (MOVE_FORWARD, 0.25, 0),
        (TURN_LEFT, 0, 10),
        (TURN_RIGHT, 0, -10),
        (TURN_RIGHT, 0, -10),
    ):
        before = world.poses[0]
        result = world.step_actions(np.array([action]))
        after = world.poses[0]
        assert not result.collided[0]
        assert np.linalg.norm(after[:2] - before[:2]) == pytest.approx(dist, abs=0.01)
        assert np.rad2deg(wrap_angle(after[2] - before[2])) == pytest.approx(dyaw, abs=0.5)
        if action == MOVE_FORWARD:  # along the heading, not sideways
            step = after[:2] - before[:2]
            assert abs(np.cos(before[2]) * step[1] - np.sin(before[2]) * step[0]) < 0.005


def _free_travel(world, xy, yaw: float, heights=(0.06, 0.3, 0.7, 1.1, 1.45)) -> float:
    """How far the agent's cylinder (radius 0.18 m) can travel along ``yaw`` from ``xy`` before
    touching a collision geom, by rays across its width and height."""
    groups = np.zeros(6, np.uint8)
    groups[3] = 1  # collision geoms; mj_ray skips fully transparent geoms, so show them
    saved = world.model.geom_rgba[:, 3].copy()
    world.model.geom_rgba[world.model.geom_group == 3, 3] = 1.0
    geomid = np.zeros(1, np.int32)
    dists = []
    for z in heights:
        for side in np.linspace(-0.179, 0.179, 15):  # across the body's width
            p = np.array([xy[0] - side * np.sin(yaw), xy[1] + side * np.cos(yaw), z])
            d = mujoco.mj_ray(
                world.model,
                world.data,
                p,
                np.array([np.cos(yaw), np.sin(yaw), 0.0]),
                groups,
                1,
                -1,
                geomid,
            )
            if d >= 0:
                dists.append(d - np.sqrt(0.18**2 - side**2))  # the rim is that far ahead
    world.model.geom_rgba[:, 3] = saved
    return min(dists)


@pytest.mark.parametrize("yaw", [np.pi, np.pi / 2, 0.4])
def test_two_hundred_steps_into_a_wall_never_cross_it(bundle, yaw):
    world = World(bundle, 1, AgentConfig())
    x, y = open_spot(bundle)
    world.set_pose(0, x, y, yaw)
    free = _free_travel(world, (x, y), yaw)
    direction = np.array([np.cos(yaw), np.sin(yaw)])
    collisions, deepest = 0, 0.0
    for _ in range(200):
        collisions += int(world.step_actions(np.array([MOVE_FORWARD])).collided[0])
        travelled = (world.poses[0, :2] - [x, y]) @ direction
        assert travelled < free + 0.005  # the body never passes the obstacle
        d = world.data
        for c in range(d.ncon):
            if world.agents[0].geom in d.contact.geom[c]:
                deepest = max(deepest, -d.contact.dist[c])
    assert deepest < 0.005  # and never sinks into it
    assert collisions >= 200 - int(free / 0.25) - 1
    assert travelled > free - 0.26  # it did drive up to the obstacle


def test_driving_into_a_loose_box_pushes_it(bundle):
    spec = mujoco.MjSpec.from_file(str(bundle.path / "scene.xml"))
    x, y = open_spot(bundle)
    box = spec.worldbody.add_body(name="loose_box", pos=[x + 0.6, y, 0.2])
    box.add_freejoint()
    box.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.15, 0.15, 0.2],
        mass=3.0,
        group=VISUAL_GROUP,
        friction=[0.4, 0.005, 0.0001],
    )
    world = World(bundle, 1, AgentConfig(), spec=spec)
    world.set_pose(0, x - 0.1, y, 0.0)
    bid = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, "loose_box")
    start_box = world.data.xpos[bid].copy()
    start_agent = world.poses[0].copy()
    collided = [world.step_actions(np.array([MOVE_FORWARD])).collided[0] for _ in range(6)]
    moved = world.data.xpos[bid][0] - start_box[0]
    assert any(collided)
    assert moved > 0.3  # pushed along, not passed through
    assert world.poses[0, 0] - start_agent[0] > 0.5
    assert world.data.xpos[bid][0] - world.poses[0, 0] > 0.15 + 0.18 - 0.03  # still in front


def _ray_frame(env, k: int, cfg: AgentConfig):
    """Depth along the optical axis and category per pixel by mj_multiRay through K."""
    group = env.group
    world = group.worlds[0]
    m, d = world.model, world.data
    cam = world.agents[k].camera
    rays = pixel_rays(cfg.K, cfg.width, cfg.height).reshape(-1, 3)
    world_dirs = optical_to_world(rays, d.cam_xmat[cam].reshape(3, 3))
    norm = np.linalg.norm(world_dirs, axis=1)
    geomid = np.zeros(len(rays), np.int32)
    dist = np.zeros(len(rays))
    groups = np.zeros(6, np.uint8)
    groups[VISUAL_GROUP] = 1
    mujoco.mj_multiRay(
        m,
        d,
        d.cam_xpos[cam].copy(),
        (world_dirs / norm[:, None]).ravel().copy(),
        groups,
        1,
        -1,
        geomid,
        dist,
        None,
        len(rays),
        100.0,
    )
    depth = np.where(geomid >= 0, dist / norm, 0.0).reshape(cfg.height, cfg.width)
    category = np.where(geomid >= 0, group.renderers[0].cat_lut[geomid + 1], 0).reshape(
        cfg.height, cfg.width
    )
    return depth, category, geomid.reshape(cfg.height, cfg.width)


@pytest.mark.parametrize("width, height", [(128, 128), (640, 480)])
def test_depth_and_segmentation_agree_with_ray_casting(bundle, width, height):
    cfg = SimConfig(agent=AgentConfig(width=width, height=height, max_depth_m=50.0), num_workers=0)
    env = MjNavVectorEnv([bundle.path] * 3, cfg)
    try:
        obs, _ = env.reset(seed=3)
        for k in range(3):
            ray_depth, ray_cat, ray_geom = _ray_frame(env, k, cfg.agent)
            depth, cat = obs["depth"][k], obs["semantic"][k]
            assert (cat == ray_cat).mean() >= 0.99
            # Silhouette edges: another geom within a pixel, or a kink in inverse depth (which is
            # affine in the image over any plane, so its second differences vanish there).
            edges = ndimage.maximum_filter(ray_geom, 3) != ndimage.minimum_filter(ray_geom, 3)
            inv = 1.0 / np.maximum(ray_depth, 1e-3)
            kink = np.abs(ndimage.laplace(inv)) > 0.01 * inv
            edges |= ndimage.binary_dilation(kink, iterations=1)
            inner = ~edges & (ray_depth > 0)
            assert inner.mean() > 0.5  # most of the frame is away from silhouettes
            assert np.abs(depth[inner] - ray_depth[inner]).max() < 0.01
            assert len(np.unique(cat)) >= 3
    finally:
        env.close()


def test_gps_and_compass_agree_with_the_true_pose(bundle):
    env = MjNavVectorEnv([bundle.path] * 2, SimConfig(num_workers=0))
    try:
        _, info = env.reset(seed=1)
        start = info["pose"].copy()
        rng = np.random.default_rng(0)
        for _ in range(15):
            obs, _, _, _, info = env.step(rng.integers(1, 4, 2))
        pose = info["pose"]
        for k in range(2):
            c, s = np.cos(start[k, 2]), np.sin(start[k, 2])
            d = pose[k, :2] - start[k, :2]
            np.testing.assert_allclose(
                obs["gps"][k], [c * d[0] + s * d[1], -s * d[0] + c * d[1]], atol=1e-5
            )
            assert obs["compass"][k, 0] == pytest.approx(
                float(wrap_angle(pose[k, 2] - start[k, 2])), abs=1e-5
            )
        assert np.abs(obs["gps"]).max() > 0.2
    finally:
        env.close()


def _rollout(scene, seed, actions, cfg):
    env = MjNavVectorEnv([scene] * 2, cfg)
    try:
        obs, info = env.reset(seed=seed)
        out = []
        for a in actions:
            obs, _, _, _, info = env.step(a)
            out.append(
                (
                    info["pose"].copy(),
                    obs["depth"].copy(),
                    obs["semantic"].copy(),
                    obs["rgb"].copy(),
                )
            )
        return out
    finally:
        env.close()


def test_same_seed_gives_the_same_trajectory_and_images(bundle):
    cfg = SimConfig(num_workers=0, modalities=["depth", "semantic", "rgb"])
    actions = [np.random.default_rng(5).integers(1, 4, 2) for _ in range(12)]
    a = _rollout(bundle.path, 11, actions, cfg)
    b = _rollout(bundle.path, 11, actions, cfg)
    c = _rollout(bundle.path, 12, actions, cfg)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            assert np.array_equal(u, v)
    assert not np.allclose(a[-1][0], c[-1][0])


def test_batched_workers_give_what_single_envs_give(bundle):
    cfg = SimConfig(num_workers=2, modalities=["depth", "semantic", "rgb"])
    vec = MjNavVectorEnv([bundle.path] * 4, cfg)
    singles = [
        MjNavEnv(bundle.path, SimConfig(modalities=["depth", "semantic", "rgb"])) for _ in range(4)
    ]
    try:
        obs, info = vec.reset(seed=4)
        poses = info["pose"].copy()
        for k, env in enumerate(singles):
            env.reset(options={"pose": poses[k]})
        rng = np.random.default_rng(2)
        for _ in range(5):
            actions = rng.integers(1, 4, 4)
            obs, _, _, _, info = vec.step(actions)
            for k, env in enumerate(singles):
                single, _, _, _, single_info = env.step(int(actions[k]))
                assert np.array_equal(info["pose"][k], single_info["pose"])
                for key in ("semantic", "instance", "gps", "compass"):
                    assert np.array_equal(obs[key][k], single[key]), key
                # Rasterisation depends a little on a tile's place in the framebuffer: depth by
                # hundredths of a millimetre, colour on a few silhouette pixels.
                assert np.abs(obs["depth"][k] - single["depth"]).max() < 1e-3
                assert (obs["rgb"][k] != single["rgb"]).any(-1).mean() < 0.01
    finally:
        vec.close()
        for env in singles:
            env.close()


def test_workers_shut_down_cleanly_and_a_crash_is_reported(bundle):
    vec = MjNavVectorEnv([bundle.path] * 2, SimConfig(num_workers=2, step_timeout_s=20))
    procs = [p for p, *_ in vec.workers]
    vec.reset(seed=0)
    procs[1].kill()
    procs[1].join()
    with pytest.raises(WorkerError, match="envs 1..1 died"):  # before or during the step
        vec.step(np.array([1, 1]))
    vec.close()
    assert not any(p.is_alive() for p in procs)
    vec2 = MjNavVectorEnv([bundle.path] * 2, SimConfig(num_workers=2))
    vec2.reset(seed=0)
    procs = [p for p, *_ in vec2.workers]
    vec2.close()
    assert all(p.exitcode == 0 for p in procs)


def test_bad_input_is_named(bundle, tmp_path):
    env = MjNavVectorEnv([bundle.path] * 2, SimConfig(num_workers=0))
    try:
        env.reset(seed=0)
        with pytest.raises(ConfigError, match="unknown action 7; allowed: 0=stop, 1=move_forward"):
            env.step(np.array([1, 7]))
        with pytest.raises(ConfigError, match=r"shape \(2,\)"):
            env.step(np.array([1, 1, 1]))
        with pytest.raises(ConfigError, match="out of range 0..1"):
            env.reset(options={"indices": [5]})
    finally:
        env.close()
    with pytest.raises(BundleError, match="does not exist"):
        MjNavVectorEnv([tmp_path / "missing"], SimConfig(num_workers=0))
    with pytest.raises(ConfigError, match="exceeds 640×480"):
        MjNavVectorEnv(
            [bundle.path], SimConfig(agent=AgentConfig(width=1024, height=768), num_workers=0)
        )
    with pytest.raises(ConfigError, match="modalities"):
        MjNavVectorEnv([bundle.path], SimConfig(modalities=["depth", "lidar"], num_workers=0))


def test_partial_reset_moves_only_the_chosen_envs(bundle):
    env = MjNavVectorEnv([bundle.path] * 3, SimConfig(num_workers=0))
    try:
        _, info = env.reset(seed=0)
        before = info["pose"].copy()
        x, y = open_spot(bundle)
        _, info = env.reset(options={"indices": [1], "poses": [[x, y, 0.5]]})
        np.testing.assert_allclose(info["pose"][1], [x, y, 0.5], atol=1e-6)
        np.testing.assert_array_equal(info["pose"][[0, 2]], before[[0, 2]])
    finally:
        env.close()


@pytest.mark.parametrize("workers", [0, 2])
def test_a_copied_env_goes_on_as_its_source_and_idle_envs_are_not_drawn(bundle, workers):
    """copy_envs: the copy has the source's pose, start (GPS, compass) and images, and under
    the same actions it moves and sees exactly as the source does; an idle env keeps its last
    images while the others are drawn anew."""
    env = MjNavVectorEnv([bundle.path] * 4, SimConfig(num_workers=workers))
    try:
        x, y = open_spot(bundle)
        env.reset(options={"poses": [[x, y, 0.3], [x, y, -2.0], [x, y, 1.0], [x, y, 2.5]]})
        for a in (MOVE_FORWARD, TURN_LEFT, MOVE_FORWARD):  # leave the start: GPS not zero
            env.step(np.array([a, TURN_RIGHT, TURN_LEFT, a]))
        src, dst = (2, 3) if workers else (0, 2)  # one render worker's envs (0, 1 | 2, 3)
        env.copy_envs([src], [dst])
        if workers:
            with pytest.raises(ConfigError, match="different workers"):
                env.copy_envs([0], [3])
        for k in ("pose", "gps", "compass", "depth", "semantic"):
            np.testing.assert_array_equal(env.buffers[k][dst], env.buffers[k][src])
        env.set_idle([1])
        idle_depth = env.buffers["depth"][1].copy()
        for a in (TURN_LEFT, MOVE_FORWARD, MOVE_FORWARD, TURN_RIGHT):
            obs, _, _, _, info = env.step(np.full(4, a))
            for k in ("pose", "gps", "compass"):
                np.testing.assert_array_equal(env.buffers[k][dst], env.buffers[k][src])
            # the same camera pose drawn in another tile of the framebuffer: the rasteriser
            # rounds a few depth values differently (≈ 3e-5 m), the labels agree
            np.testing.assert_allclose(obs["depth"][dst], obs["depth"][src], atol=1e-4, rtol=0)
            assert (obs["semantic"][dst] != obs["semantic"][src]).mean() < 1e-3
        assert not np.array_equal(info["pose"][dst], info["pose"][1])
        np.testing.assert_array_equal(obs["depth"][1], idle_depth)  # not drawn: as it was
        env.set_idle([1], idle=False)
        env.step(np.full(4, TURN_LEFT))
        assert not np.array_equal(env.buffers["depth"][1], idle_depth)  # drawn again
    finally:
        env.close()


@pytest.fixture(scope="module")
def other_bundle(library, tmp_path_factory):
    from mjnav.scene.bundle import BundleConfig, write_bundle
    from mjnav.scene.house import HouseConfig, generate_house, house_scene
    from mjnav.scene.loader import load_bundle

    house = generate_house(1_000_004, HouseConfig(size="small"), library=library)
    out = tmp_path_factory.mktemp("other") / "house"
    return load_bundle(write_bundle(house_scene(house), out, BundleConfig()))


def test_renderers_of_different_houses_in_one_thread_draw_their_own_images(bundle, other_bundle):
    """The engine keeps several houses open in one process: each renderer must draw in its own
    GL context (drawing in the last-made one read another house's framebuffer, or a freed one)."""
    cfg = SimConfig(num_workers=0, modalities=["depth", "semantic", "rgb"])
    pose = np.array([*open_spot(bundle), 0.3])
    a = MjNavEnv(bundle.path, cfg)
    try:
        first = {k: v.copy() for k, v in a.reset(options={"pose": pose})[0].items()}
        b = MjNavEnv(other_bundle.path, cfg)  # its context is made current
        there = np.array([*open_spot(other_bundle, 0.5), 0.3])
        other = {k: v.copy() for k, v in b.reset(options={"pose": there})[0].items()}
        assert not np.array_equal(other["depth"], first["depth"])
        again = a.reset(options={"pose": pose})[0]
        for k in ("depth", "semantic", "rgb"):
            assert np.array_equal(again[k], first[k]), k
        b.close()  # the context that was current is freed
        again = a.reset(options={"pose": pose})[0]
        for k in ("depth", "semantic", "rgb"):
            assert np.array_equal(again[k], first[k]), k
    finally:
        a.close()


def test_gymnasiums_own_checker_passes_on_the_single_env(bundle):
    """Gymnasium's ``check_env``: spaces, seeding, observations in their spaces, and new
    observation data on every call (users keep what they are given)."""
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = MjNavEnv(bundle.path, SimConfig(num_workers=0))
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, skip_render_check=True)
        # no warning about our spaces or observations (unbounded boxes, dtypes, out of space)
        ours = [
            str(w.message) for w in caught if "mjnav" in str(w.filename) or "Box" in str(w.message)
        ]
        assert not ours, ours
        assert env.observation_space["depth"].high.max() == env.vec.cfg.agent.max_depth_m
    finally:
        env.close()


@pytest.mark.parametrize("workers", [0, 2])
def test_a_kept_observation_stays_as_it_was_after_later_steps(bundle, workers):
    """The default copies (as Gymnasium's vector envs do); ``copy=False`` hands out views of the
    shared buffers, which the next step overwrites (documented, for loops that consume at once)."""
    for copy in (True, False):
        vec = MjNavVectorEnv([bundle.path] * 2, SimConfig(num_workers=workers), copy=copy)
        try:
            obs, info = vec.reset(seed=3)
            kept = {k: v.copy() for k, v in obs.items()}
            kept_pose = info["pose"].copy()
            for _ in range(3):
                new, _, _, _, new_info = vec.step(np.array([MOVE_FORWARD, TURN_LEFT]))
            assert not np.array_equal(new_info["pose"], kept_pose)  # the agents moved
            assert not np.array_equal(new["depth"], kept["depth"])
            for k in kept:
                if copy:
                    np.testing.assert_array_equal(obs[k], kept[k], err_msg=k)
                    assert not np.shares_memory(obs[k], new[k]), k
                else:
                    assert np.shares_memory(obs[k], new[k]), k
            if copy:
                np.testing.assert_array_equal(info["pose"], kept_pose)
        finally:
            vec.close()
