"""The agent: a planar differential-drive base added to a scene with ``MjSpec``.

The base has slide joints along world x and y and a hinge about z, driven by velocity actuators
that the controller commands with diff-drive kinematics (forward speed along the heading, turn
rate, zero sideways): it moves by physics and collides with the scene's convex collision geoms,
which stop or deflect it. Agents never collide with each other (contype 2, conaffinity 1 against
the scene's 1/1) and are not drawn in the agents' own cameras (geom group 4), so many agents can
share one world. Camera on the body at ``camera_height_m``, looking along the body's +x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjnav.camera import camera_quat, intrinsics, vertical_fov_deg
from mjnav.errors import ConfigError
from mjnav.geometry import CAMERA_HEIGHT_M, Body
from mjnav.sim.robot import RobotConfig, attach_robot

AGENT_GROUP = 4
SERVO_STIFFNESS = 2.0
SENSOR_CONTYPE = 4  # nonzero, so MuJoCo keeps the shell in the body's collision BVH
MAX_FRAMEBUFFER = (640, 480)


@dataclass
class AgentConfig:
    """Schema of ``agent:`` in ``conf/sim/default.yaml`` (thesis table A.1 and L2M's sensor height)."""

    body: Body = field(default_factory=Body)  # must be the body the scene's bundle was made for
    camera_height_m: float = CAMERA_HEIGHT_M
    hfov_deg: float = 79.0
    width: int = 128
    height: int = 128
    forward_m: float = 0.25
    turn_deg: float = 10.0
    max_speed_mps: float = 0.85
    max_turn_rate_dps: float = 180.0
    ground_clearance_m: float = 0.05  # obstacles lower than this pass under the base
    lookahead_m: float = 0.045  # static obstacles are sensed this early (> a sub-step's travel)
    mass_kg: float = 20.0
    max_force_n: float = 1500.0
    timestep_s: float = 0.05
    action_substeps: int = 8  # physics steps per discrete action (0.4 s at 0.05 s)
    near_m: float = 0.01
    min_depth_m: float = 0.0
    max_depth_m: float = 10.0
    robot: RobotConfig = field(default_factory=RobotConfig)  # a user robot instead of the base

    def validate(self) -> None:
        if not (1 <= self.width <= MAX_FRAMEBUFFER[0] and 1 <= self.height <= MAX_FRAMEBUFFER[1]):
            raise ConfigError(
                f"agent.width × agent.height = {self.width}×{self.height} exceeds "
                f"{MAX_FRAMEBUFFER[0]}×{MAX_FRAMEBUFFER[1]}"
            )
        if not 1.0 <= self.hfov_deg <= 170.0:
            raise ConfigError(f"agent.hfov_deg={self.hfov_deg} must lie in [1, 170]")
        if not 0 < self.camera_height_m <= self.body.height_m + 0.5:
            raise ConfigError(f"agent.camera_height_m={self.camera_height_m} is off the body")
        if self.max_speed_mps * self.timestep_s >= self.lookahead_m:
            raise ConfigError(
                f"agent.max_speed_mps × agent.timestep_s = {self.max_speed_mps * self.timestep_s:.3f} m "
                f"per sub-step must stay below agent.lookahead_m = {self.lookahead_m}"
            )
        if self.lookahead_m >= self.ground_clearance_m:
            raise ConfigError(
                "agent.lookahead_m must be smaller than agent.ground_clearance_m (the floor)"
            )
        if self.forward_m / (self.action_substeps * self.timestep_s) > self.max_speed_mps:
            raise ConfigError(
                f"a {self.forward_m} m move in {self.action_substeps} sub-steps of {self.timestep_s} s "
                f"needs more than agent.max_speed_mps = {self.max_speed_mps}; raise action_substeps"
            )

    @property
    def K(self) -> np.ndarray:
        return intrinsics(self.hfov_deg, self.width, self.height)


def add_agent(spec: mujoco.MjSpec, index: int, cfg: AgentConfig) -> None:
    """Add agent ``index`` (bodies, joints, actuators, camera named ``agent<i>_*``) to ``spec``."""
    p = f"agent{index}_"
    body = spec.worldbody.add_body(name=p + "base", pos=[0.0, 0.0, 0.0])
    for name, kind, axis in (
        ("x", mujoco.mjtJoint.mjJNT_SLIDE, [1, 0, 0]),
        ("y", mujoco.mjtJoint.mjJNT_SLIDE, [0, 1, 0]),
        ("yaw", mujoco.mjtJoint.mjJNT_HINGE, [0, 0, 1]),
    ):
        body.add_joint(name=p + name, type=kind, axis=axis, armature=0.01)
    body.add_geom(
        name=p + "body",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[cfg.body.radius_m, (cfg.body.height_m - cfg.ground_clearance_m) / 2, 0],
        pos=[0, 0, (cfg.body.height_m + cfg.ground_clearance_m) / 2],
        mass=cfg.mass_kg,
        contype=2,
        conaffinity=1,
        group=AGENT_GROUP,
        rgba=[0.9, 0.3, 0.1, 1],
        friction=[0.3, 0.005, 0.0001],
    )
    # A sensing shell ``lookahead_m`` wider than the body. It takes no part in the physics
    # (contype 4 meets no conaffinity bit of the scene); the world switches it on for a
    # separate collision pass that
    # tells the controller how close static obstacles are before the body reaches them, so a
    # sub-step never carries the base into a wall. (A margin on the body would not do: MuJoCo 4
    # makes contacts inside the margin active, and they push the body off walls.)
    body.add_geom(
        name=p + "sensor",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[
            cfg.body.radius_m + cfg.lookahead_m,
            (cfg.body.height_m - cfg.ground_clearance_m) / 2,
            0,
        ],
        pos=[0, 0, (cfg.body.height_m + cfg.ground_clearance_m) / 2],
        mass=0.0,
        density=0.0,
        contype=SENSOR_CONTYPE,
        conaffinity=0,
        group=AGENT_GROUP,
        rgba=[0, 0, 0, 0],
    )
    body.add_camera(
        name=p + "camera",
        pos=[0.0, 0.0, cfg.camera_height_m],
        quat=list(camera_quat(0.0)),
        fovy=vertical_fov_deg(cfg.hfov_deg, cfg.width, cfg.height),
    )
    inertia_yaw = 0.5 * cfg.mass_kg * cfg.body.radius_m**2
    for name, gain in (("x", cfg.mass_kg), ("y", cfg.mass_kg), ("yaw", inertia_yaw)):
        act = spec.add_actuator(
            name=p + "v" + name, target=p + name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        # A stiff velocity servo; implicit integration keeps it stable at a 0.05 s timestep.
        act.set_to_velocity(kv=SERVO_STIFFNESS * gain / cfg.timestep_s)
        act.forcelimited = True
        limit = cfg.max_force_n if name != "yaw" else cfg.max_force_n * cfg.body.radius_m
        act.forcerange = [-limit, limit]


def prepare_world_spec(spec: mujoco.MjSpec, num_agents: int, cfg: AgentConfig) -> None:
    """Physics and visual settings for a world with ``num_agents`` agents (the built-in base, or
    the user robot of ``cfg.robot``)."""
    cfg.validate()
    spec.option.timestep = cfg.timestep_s if not cfg.robot.enabled else min(cfg.timestep_s, 0.005)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81]
    extent = spec.stat.extent if spec.stat.extent > 0 else 20.0
    spec.visual.map.znear = cfg.near_m / extent
    for k in range(num_agents):
        if cfg.robot.enabled:
            attach_robot(spec, k, cfg.robot)
        else:
            add_agent(spec, k, cfg)


@dataclass
class AgentHandles:
    """Indices of one agent's joints, actuators, geom and camera in a compiled model."""

    qpos: np.ndarray  # (3,) qpos addresses of x, y, yaw
    qvel: np.ndarray  # (3,)
    ctrl: np.ndarray  # (3,) actuator ids
    geom: int
    sensor: int
    camera: int
    body: int

    @classmethod
    def find(cls, model: mujoco.MjModel, index: int) -> AgentHandles:
        p = f"agent{index}_"
        joints = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, p + n) for n in ("x", "y", "yaw")
        ]
        if min(joints) < 0:
            raise ConfigError(f"the model has no agent {index}")
        acts = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, p + "v" + n)
            for n in ("x", "y", "yaw")
        ]
        return cls(
            np.array([model.jnt_qposadr[j] for j in joints]),
            np.array([model.jnt_dofadr[j] for j in joints]),
            np.array(acts),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, p + "body"),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, p + "sensor"),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, p + "camera"),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, p + "base"),
        )
