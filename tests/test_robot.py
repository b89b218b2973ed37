"""A user's own MJCF robot, attached with MjSpec in place of the built-in base."""

import numpy as np
import pytest
from conftest import open_spot

from mjnav.errors import ConfigError
from mjnav.sim.agent import AgentConfig
from mjnav.sim.envs import SimConfig
from mjnav.sim.robot import RobotConfig
from mjnav.sim.vector import MjNavVectorEnv
from mjnav.sim.world import MOVE_FORWARD, TURN_LEFT, World, wrap_angle

ROBOT_XML = """
<mujoco model="tiny_diff_drive">
  <compiler angle="radian"/>
  <worldbody>
    <body name="chassis" pos="0 0 0.06">
      <geom type="box" size="0.14 0.11 0.03" pos="0 0 0.03" mass="6" rgba="0.2 0.4 0.8 1"/>
      <geom type="cylinder" size="0.04 0.45" pos="0 0 0.5" mass="0.5"/>
      <camera name="eye" pos="0.05 0 1.19" xyaxes="0 -1 0 0 0 1" fovy="60"/>
      <geom name="caster_front" type="sphere" size="0.03" pos="0.11 0 -0.025" friction="0 0 0" mass="0.05"/>
      <geom name="caster_back" type="sphere" size="0.03" pos="-0.11 0 -0.025" friction="0 0 0" mass="0.05"/>
      <body name="left_wheel" pos="0 0.14 0">
        <joint name="left_hinge" type="hinge" axis="0 1 0" damping="0.01"/>
        <geom type="cylinder" size="0.06 0.015" euler="1.5708 0 0" mass="0.4" friction="1.5 0.01 0.001"/>
      </body>
      <body name="right_wheel" pos="0 -0.14 0">
        <joint name="right_hinge" type="hinge" axis="0 1 0" damping="0.01"/>
        <geom type="cylinder" size="0.06 0.015" euler="1.5708 0 0" mass="0.4" friction="1.5 0.01 0.001"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="left_motor" joint="left_hinge" kv="4" forcerange="-6 6" forcelimited="true"/>
    <velocity name="right_motor" joint="right_hinge" kv="4" forcerange="-6 6" forcelimited="true"/>
  </actuator>
</mujoco>
"""


@pytest.fixture
def robot_cfg(tmp_path) -> AgentConfig:
    path = tmp_path / "robot.xml"
    path.write_text(ROBOT_XML)
    robot = RobotConfig(
        mjcf=str(path),
        base_body="chassis",
        camera="eye",
        left_actuator="left_motor",
        right_actuator="right_motor",
        wheel_radius_m=0.06,
        track_width_m=0.28,
    )
    return AgentConfig(robot=robot)


def test_a_user_robot_drives_by_its_wheels_through_the_actions(bundle, robot_cfg):
    world = World(bundle, 1, robot_cfg)
    x, y = open_spot(bundle)
    world.set_pose(0, x, y, 0.5)
    for _ in range(20):  # let it settle on its wheels
        world.step_velocity(np.zeros(1), np.zeros(1), 0.05)
    for action, dist, dyaw in (
        (MOVE_FORWARD, 0.25, 0.0),
        (TURN_LEFT, 0.0, 10.0),
        (MOVE_FORWARD, 0.25, 0.0),
    ):
        before = world.poses[0]
        result = world.step_actions(np.array([action]))
        after = world.poses[0]
        assert not result.collided[0]
        assert np.linalg.norm(after[:2] - before[:2]) == pytest.approx(dist, abs=0.01)
        assert np.rad2deg(wrap_angle(after[2] - before[2])) == pytest.approx(dyaw, abs=0.5)
    wheel = world.model.actuator("agent0_left_motor").id
    assert world.model.actuator_trnid[wheel][0] >= 0  # really driven through its actuators


def test_a_user_robot_renders_from_its_own_camera(bundle, robot_cfg):
    env = MjNavVectorEnv([bundle.path] * 2, SimConfig(agent=robot_cfg, num_workers=0))
    try:
        obs, _ = env.reset(seed=1)
        assert (obs["depth"] > 0).mean() > 0.9
        assert len(np.unique(obs["semantic"][0])) >= 2
        obs, _, _, _, info = env.step(np.array([1, 2]))
        assert np.isfinite(info["pose"]).all()
    finally:
        env.close()


def test_robot_config_errors_name_what_is_missing(bundle, robot_cfg, tmp_path):
    bad = AgentConfig(robot=RobotConfig(**{**vars(robot_cfg.robot), "camera": "nose"}))
    with pytest.raises(ConfigError, match="no camera named 'nose'; it has: eye"):
        World(bundle, 1, bad)
    missing = AgentConfig(
        robot=RobotConfig(**{**vars(robot_cfg.robot), "mjcf": str(tmp_path / "none.xml")})
    )
    with pytest.raises(ConfigError, match="does not exist"):
        World(bundle, 1, missing)
