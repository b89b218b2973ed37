"""Bring your own robot: any MJCF robot with a camera and two driven wheels, attached to a scene
with ``MjSpec.attach`` in place of the built-in planar base.

The controls map onto the actions by diff-drive kinematics: a forward speed v and a turn rate ω
become wheel speeds ω_l = (v − ω·track/2) / r and ω_r = (v + ω·track/2) / r, sent to the robot's
two velocity actuators. The robot moves by its own physics (wheel friction), so its motion is as
good as its model; the world closes the loop on its measured pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mjnav.errors import ConfigError


@dataclass
class RobotConfig:
    """A user robot (schema of ``conf/sim/robot/*.yaml``). Empty ``mjcf``: the built-in base."""

    mjcf: str = ""
    base_body: str = ""  # the robot's root body (gets a free joint if it has none)
    camera: str = ""  # the camera that gives the observations
    left_actuator: str = ""  # velocity actuators (rad/s) of the left and right wheels
    right_actuator: str = ""
    wheel_radius_m: float = 0.05
    track_width_m: float = 0.3
    settle_substeps: int = 300  # at most this many extra closed-loop sub-steps per action

    @property
    def enabled(self) -> bool:
        return bool(self.mjcf)


def _named(spec: mujoco.MjSpec, kind: str, name: str, path: str):
    items = {"body": spec.bodies, "camera": spec.cameras, "actuator": spec.actuators}[kind]
    names = [x.name for x in items]
    if name not in names:
        raise ConfigError(
            f"{path}: no {kind} named '{name}'; it has: {', '.join(n for n in names if n) or 'none'}"
        )
    return items[names.index(name)]


def attach_robot(spec: mujoco.MjSpec, index: int, cfg: RobotConfig) -> None:
    """Attach robot ``index`` (names prefixed ``agent<i>_``) to the scene ``spec``."""
    path = Path(cfg.mjcf)
    if not path.is_file():
        raise ConfigError(f"robot file {path} does not exist; set agent.robot.mjcf to an MJCF file")
    child = mujoco.MjSpec.from_file(str(path))
    base = _named(child, "body", cfg.base_body, str(path))
    _named(child, "camera", cfg.camera, str(path))
    for act in (cfg.left_actuator, cfg.right_actuator):
        _named(child, "actuator", act, str(path))
    if not any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in base.joints):
        base.add_freejoint()
    frame = spec.worldbody.add_frame()
    spec.attach(child, prefix=f"agent{index}_", frame=frame)


@dataclass
class RobotHandles:
    """One attached robot's addresses in the compiled model."""

    qpos: int  # first qpos address of its free joint (x, y, z, quaternion)
    qvel: int
    dofs: np.ndarray  # all dof addresses of the robot (to brake it between actions)
    left: int
    right: int
    camera: int
    body: int
    geoms: np.ndarray
    z0: float

    @property
    def geom(self) -> int:
        return int(self.geoms[0])

    @classmethod
    def find(cls, model: mujoco.MjModel, index: int, cfg: RobotConfig) -> RobotHandles:
        p = f"agent{index}_"
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, p + cfg.base_body)
        joint = next(
            j
            for j in range(model.njnt)
            if model.jnt_bodyid[j] == body and model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
        )
        subtree = [b for b in range(model.nbody) if _is_descendant(model, b, body)]
        dofs = np.array([d for d in range(model.nv) if model.dof_bodyid[d] in subtree])
        geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in subtree])
        return cls(
            int(model.jnt_qposadr[joint]),
            int(model.jnt_dofadr[joint]),
            dofs,
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, p + cfg.left_actuator),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, p + cfg.right_actuator),
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, p + cfg.camera),
            body,
            geoms,
            float(model.body_pos[body][2]),
        )


def _is_descendant(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False


def wheel_speeds(
    v: np.ndarray, omega: np.ndarray, cfg: RobotConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Diff-drive inverse kinematics: (left, right) wheel speeds in rad/s."""
    half = cfg.track_width_m / 2
    return (v - omega * half) / cfg.wheel_radius_m, (v + omega * half) / cfg.wheel_radius_m


def yaw_of(quat: np.ndarray) -> np.ndarray:
    """Heading (rad) of MuJoCo (w, x, y, z) quaternions (…, 4)."""
    w, x, y, z = np.moveaxis(np.asarray(quat), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
