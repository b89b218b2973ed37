"""A world: one scene bundle with N agents in one MuJoCo model, stepped by a closed-loop
controller that turns the thesis's discrete actions (or continuous (v, ω) commands) into wheel
speeds over physics sub-steps.

Policy on contact with static obstacles (docs/simulator.md): the built-in base never overlaps
one by more than 2 mm — its sensing shell caps the speed a sub-step ahead and braking is
immediate. A user robot (``AgentConfig.robot``) is stopped by its own physics instead."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy import ndimage

from mjnav.errors import ConfigError
from mjnav.geometry import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, wrap_angle
from mjnav.scene.loader import SceneBundle
from mjnav.sim.agent import AgentConfig, AgentHandles, prepare_world_spec
from mjnav.sim.robot import RobotHandles, wheel_speeds, yaw_of

CONTACT_M = 0.003  # closer than this counts as touching
CLEARANCE_M = 0.002  # how close the controller lets the base come to a static obstacle
SETTLED_M, SETTLED_RAD = 0.003, np.deg2rad(0.2)  # when a user robot's action is done
SETTLE_TIME_S = 0.05  # P-control time constant of that last phase


@dataclass
class StepResult:
    collided: np.ndarray  # (N,) bool: the action met an obstacle
    substeps: int


class World:
    """One scene with ``num_agents`` agents. Agents are invisible to each other's cameras."""

    def __init__(
        self,
        bundle: SceneBundle,
        num_agents: int,
        cfg: AgentConfig,
        spec: mujoco.MjSpec | None = None,
    ):
        if num_agents < 1:
            raise ConfigError(f"a world needs at least one agent, got {num_agents}")
        self.bundle, self.cfg, self.num_agents = bundle, cfg, num_agents
        spec = spec or mujoco.MjSpec.from_file(str(bundle.path / "scene.xml"))
        prepare_world_spec(spec, num_agents, cfg)
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.robot = cfg.robot if cfg.robot.enabled else None
        self._geom_agent = np.full(self.model.ngeom, -1, dtype=np.int64)  # body geom → agent
        self._sensor_agent = np.full(self.model.ngeom, -1, dtype=np.int64)  # sensing shell → agent
        if self.robot is not None:
            self._init_robots()
        else:
            self._init_bases()
        mujoco.mj_forward(self.model, self.data)

    def _init_bases(self) -> None:
        self.agents = [AgentHandles.find(self.model, k) for k in range(self.num_agents)]
        self._qpos = np.stack([a.qpos for a in self.agents])  # (N, 3)
        self._qvel = np.stack([a.qvel for a in self.agents])
        self._ctrl = np.stack([a.ctrl for a in self.agents])
        for k, a in enumerate(self.agents):
            self._geom_agent[a.geom] = k
            self._sensor_agent[a.sensor] = k
        # Free space around each navigation cell (m): where it exceeds what one sub-step can
        # close, the sensing pass is skipped.
        nav, spec = self.bundle.navigation, self.bundle.nav_spec
        self._clearance = ndimage.distance_transform_edt(nav) * spec.cell_m + self.cfg.body.radius_m
        self._bodies = np.array([a.geom for a in self.agents])
        self._sensors = np.array([a.sensor for a in self.agents])
        self._probe = mujoco.MjData(self.model)

    def _init_robots(self) -> None:
        self.agents = [RobotHandles.find(self.model, k, self.robot) for k in range(self.num_agents)]
        for k, a in enumerate(self.agents):
            self._geom_agent[a.geoms] = k
        floor = {
            f"o{o['id']}_c"
            for o in self.bundle.manifest["objects"]
            if o["category"] == "free-space"
        }
        self._floor = np.array(
            [
                g
                for g in range(self.model.ngeom)
                if (mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) or "").rsplit(
                    "c", 1
                )[0]
                + "c"
                in floor
            ],
            dtype=np.int64,
        )

    # -- state ---------------------------------------------------------------------------------
    @property
    def poses(self) -> np.ndarray:
        """(N, 3) true poses x, y (m) and yaw (rad, wrapped)."""
        p = self._state()
        p[:, 2] = wrap_angle(p[:, 2])
        return p

    def _state(self) -> np.ndarray:
        """(N, 3) x, y, yaw; the base's yaw is its hinge angle (not wrapped)."""
        if self.robot is None:
            return self.data.qpos[self._qpos].copy()
        bodies = [a.body for a in self.agents]
        return np.concatenate(
            [self.data.xpos[bodies][:, :2], yaw_of(self.data.xquat[bodies])[:, None]], 1
        )

    def set_pose(self, agent: int, x: float, y: float, yaw: float) -> None:
        if self.robot is None:
            self.data.qpos[self._qpos[agent]] = [x, y, yaw]
            self.data.qvel[self._qvel[agent]] = 0.0
            self.data.ctrl[self._ctrl[agent]] = 0.0
        else:
            a = self.agents[agent]
            self.data.qpos[a.qpos : a.qpos + 7] = [
                x,
                y,
                a.z0,
                np.cos(yaw / 2),
                0.0,
                0.0,
                np.sin(yaw / 2),
            ]
            self.data.qvel[a.dofs] = 0.0
            self.data.ctrl[[a.left, a.right]] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def _agent_state_addresses(self, agent: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(qpos addresses, dof addresses, actuator ids) of one agent's joints and motors."""
        m, a = self.model, self.agents[agent]
        if self.robot is None:
            return a.qpos, a.qvel, a.ctrl
        joints = np.unique(m.dof_jntid[a.dofs])
        size = {
            int(mujoco.mjtJoint.mjJNT_FREE): 7,
            int(mujoco.mjtJoint.mjJNT_BALL): 4,
        }
        qpos = np.concatenate(
            [
                np.arange(m.jnt_qposadr[j], m.jnt_qposadr[j] + size.get(int(m.jnt_type[j]), 1))
                for j in joints
            ]
        )
        return qpos, np.asarray(a.dofs), np.array([a.left, a.right])

    def copy_agent(self, src: int, dst: int) -> None:
        """Agent ``dst`` takes agent ``src``'s physical state: joint positions (the yaw as it
        is, not wrapped), speeds, the solver's warm start, commands. Agents do not touch each
        other, so from here on ``dst`` moves as ``src`` would."""
        (qs, vs, cs), (qd, vd, cd) = (
            self._agent_state_addresses(src),
            self._agent_state_addresses(dst),
        )
        d = self.data
        d.qpos[qd] = d.qpos[qs]
        d.qvel[vd] = d.qvel[vs]
        d.qacc_warmstart[vd] = d.qacc_warmstart[vs]
        d.ctrl[cd] = d.ctrl[cs]
        if self.model.na:
            src_act, dst_act = self.model.actuator_actadr[cs], self.model.actuator_actadr[cd]
            keep = (src_act >= 0) & (dst_act >= 0)
            d.act[dst_act[keep]] = d.act[src_act[keep]]
        mujoco.mj_forward(self.model, self.data)

    def _contacts(self) -> np.ndarray:
        """(N,) bool: agents touching (within 3 mm of) something this sub-step."""
        hit = np.zeros(self.num_agents, dtype=bool)
        n = self.data.ncon
        if n:
            c = self.data.contact
            pairs = c.geom[:n]
            near = c.dist[:n] < CONTACT_M
            if self.robot is not None:  # wheels and casters on the floor are not collisions
                near &= ~np.isin(pairs, self._floor).any(1)
            geoms = pairs[near].ravel()
            hit[self._geom_agent[geoms][self._geom_agent[geoms] >= 0]] = True
        return hit

    def _near_obstacles(self, v: np.ndarray) -> bool:
        """Whether any moving agent may reach a static obstacle this sub-step (by the bundle's
        navigation grid: distance to the nearest obstacle cell, conservatively)."""
        spec = self.bundle.nav_spec
        xy = self._state()[:, :2]
        rc = spec.to_cell(xy)
        inside = (
            (rc[:, 0] >= 0)
            & (rc[:, 0] < spec.shape[0])
            & (rc[:, 1] >= 0)
            & (rc[:, 1] < spec.shape[1])
        )
        rc = np.clip(rc, 0, np.array(spec.shape) - 1)
        free = np.where(inside, self._clearance[rc[:, 0], rc[:, 1]], 0.0)
        # the grid is coarse: the agent may be a cell diagonal off its cell's centre, and the
        # inflated obstacle edge another cell off the true one
        reach = (
            self.cfg.body.radius_m
            + np.abs(v) * self.cfg.timestep_s
            + self.cfg.lookahead_m
            + 2.5 * spec.cell_m
        )
        return bool(np.any((v != 0) & (free <= reach)))

    def _probe_contacts(self) -> mujoco.MjData:
        """Collide the agents' sensing shells (not their bodies) at the current pose, in a
        separate MjData so the physics is untouched."""
        m, probe = self.model, self._probe
        probe.qpos[:] = self.data.qpos
        saved = m.geom_contype[self._bodies].copy(), m.geom_conaffinity[self._bodies].copy()
        m.geom_contype[self._bodies] = m.geom_conaffinity[self._bodies] = 0
        m.geom_conaffinity[self._sensors] = 1
        try:
            mujoco.mj_kinematics(m, probe)
            mujoco.mj_collision(m, probe)
        finally:
            m.geom_conaffinity[self._sensors] = 0
            m.geom_contype[self._bodies], m.geom_conaffinity[self._bodies] = saved
        return probe

    def _limit_to_static_obstacles(
        self, v: np.ndarray, yaw: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cap each agent's forward speed so that one sub-step does not carry it into a static
        obstacle ahead (its sensing shell meets them ``lookahead_m`` early); loose objects are
        not avoided, they are pushed. Returns the speeds and which agents were blocked."""
        blocked = np.zeros(self.num_agents, dtype=bool)
        if self.robot is not None or not np.any(v) or not self._near_obstacles(v):
            return v, blocked  # a user robot has no sensing shell: its own physics stops it
        probe = self._probe_contacts()
        n = probe.ncon
        if not n:
            return v, blocked
        c, dt = probe.contact, self.cfg.timestep_s
        g1, g2 = c.geom[:n, 0], c.geom[:n, 1]
        xy = self._state()[:, :2]
        for i in np.nonzero((self._sensor_agent[g1] >= 0) | (self._sensor_agent[g2] >= 0))[0]:
            a1, a2 = self._sensor_agent[g1[i]], self._sensor_agent[g2[i]]
            k, other = (a1, g2[i]) if a1 >= 0 else (a2, g1[i])
            if self.model.body_dofnum[self.model.geom_bodyid[other]] > 0 or v[k] == 0:
                continue  # loose objects are pushed, not avoided
            direction, gap = self._horizontal_gap(k, i, c, 1.0 if a1 >= 0 else -1.0, xy)
            approach = (np.cos(yaw[k]) * direction[0] + np.sin(yaw[k]) * direction[1]) * np.sign(
                v[k]
            )
            if approach <= 0.05:
                continue
            room = max(gap - CLEARANCE_M, 0.0) / approach
            if abs(v[k]) * dt > room:
                v[k] = np.sign(v[k]) * room / dt
                blocked[k] = True
        return v, blocked

    def _horizontal_gap(
        self, k: int, i: int, contact, sign: float, xy: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Horizontal direction (2,) from agent ``k`` to the obstacle of probe contact ``i`` and
        the room (m) between the body and it. A contact whose normal is mostly vertical — an
        obstacle that reaches only a little into the body's height, a mat a centimetre above its
        ground clearance, a picture's frame at its top — says nothing about the horizontal room
        (MuJoCo resolves it upwards, which the planar base ignores): then the direction is to
        the contact point and there is no room, so the agent stops where its shell, 4.5 cm
        wider than the body, first meets the obstacle."""
        normal = contact.frame[i, :3] * sign  # from the agent to the obstacle
        horizontal = float(np.hypot(normal[0], normal[1]))
        if horizontal >= 0.5:
            return normal[:2] / horizontal, float(contact.dist[i]) + self.cfg.lookahead_m
        offset = contact.pos[i, :2] - xy[k]
        reach = float(np.hypot(*offset))
        return (offset / reach if reach > 1e-9 else np.zeros(2)), 0.0

    # -- control -------------------------------------------------------------------------------
    def _command(self, v: np.ndarray, omega: np.ndarray, yaw: np.ndarray) -> None:
        """Diff-drive: forward speed ``v`` (m/s) along the heading, turn rate ``omega`` (rad/s)."""
        if self.robot is not None:
            left, right = wheel_speeds(v, omega, self.robot)
            self.data.ctrl[[a.left for a in self.agents]] = left
            self.data.ctrl[[a.right for a in self.agents]] = right
            return
        ctrl = np.stack([v * np.cos(yaw), v * np.sin(yaw), omega], 1)
        self.data.ctrl[self._ctrl] = ctrl
        # The servos follow a command with a lag (two thirds of the way per step): slowing down
        # for an obstacle, the body would coast on into it. Braking is immediate: an agent
        # commanded slower than it moves starts the step at the commanded speed (speeding up,
        # and pushing loose objects, stay with the servos).
        qvel = self.data.qvel[self._qvel[:, :2]]  # (N, 2)
        now = qvel[:, 0] * np.cos(yaw) + qvel[:, 1] * np.sin(yaw)
        brake = (np.abs(v) < np.abs(now)) | (v * now < 0)
        self.data.qvel[self._qvel[brake, :2]] = ctrl[brake, :2]

    def step_actions(
        self,
        actions: np.ndarray,
        distance_m: np.ndarray | None = None,
        turn_rad: np.ndarray | None = None,
    ) -> StepResult:
        """Execute one discrete action per agent (stop, move_forward, turn_left, turn_right).

        Over ``action_substeps`` physics steps each agent is commanded the speed that reaches its
        target in the time left (diff-drive: along its heading, no sideways motion). An agent
        that touches an obstacle stops there (its action ends early) and is reported as collided.
        ``distance_m`` / ``turn_rad`` (N,) override the nominal 0.25 m / 10° (actuation noise).
        """
        actions = np.asarray(actions)
        cfg, dt = self.cfg, self.model.opt.timestep
        q0 = self._state()
        dist = np.where(
            actions == MOVE_FORWARD, cfg.forward_m if distance_m is None else distance_m, 0.0
        )
        turn = np.deg2rad(cfg.turn_deg) if turn_rad is None else np.asarray(turn_rad)
        dyaw = np.where(actions == TURN_LEFT, turn, np.where(actions == TURN_RIGHT, -turn, 0.0))
        heading = np.stack([np.cos(q0[:, 2]), np.sin(q0[:, 2])], 1)
        target_xy = q0[:, :2] + dist[:, None] * heading
        target_yaw = q0[:, 2] + dyaw
        active = actions != STOP
        collided = np.zeros(self.num_agents, dtype=bool)
        frozen, frozen_q = np.zeros(self.num_agents, dtype=bool), np.zeros((self.num_agents, 3))
        vmax, wmax = cfg.max_speed_mps, np.deg2rad(cfg.max_turn_rate_dps)
        horizon = int(round(cfg.action_substeps * cfg.timestep_s / dt))
        settle = self.robot.settle_substeps if self.robot is not None else 0
        n = 0
        for n in range(1, horizon + settle + 1):
            q = self._state()
            err_f = np.einsum("ij,ij->i", target_xy - q[:, :2], heading)
            err_yaw = wrap_angle(target_yaw - q[:, 2])
            if n > horizon:  # a user robot's own dynamics may need a few more steps: P-control
                active &= (np.abs(err_f) > SETTLED_M) | (np.abs(err_yaw) > SETTLED_RAD)
            left = (horizon - n + 1) * dt if n <= horizon else SETTLE_TIME_S
            v = np.where(active, np.clip(err_f / left, -vmax, vmax), 0.0)
            w = np.where(active, np.clip(err_yaw / left, -wmax, wmax), 0.0)
            v, blocked = self._limit_to_static_obstacles(v, q[:, 2])
            self._command(v, w, q[:, 2])
            mujoco.mj_step(self.model, self.data)
            hit = (blocked | self._contacts()) & active & (np.abs(err_f) > CONTACT_M)
            collided |= hit
            active &= ~(hit & (np.abs(w) < 1e-9))  # an obstacle ends a move where it stopped
            if self.robot is None:
                ended = ~active & ~frozen  # done this sub-step: keep the pose it ended in
                frozen_q[ended] = self.data.qpos[self._qpos[ended]]
                frozen |= ended
            if not active.any():
                break
        if self.robot is None and frozen.any():
            # Agents share the world's sub-steps: an agent whose action ended keeps the pose it
            # had then (as if it were alone, when the loop would have stopped there), not the
            # one that resting contacts give it over the others' remaining sub-steps.
            self.data.qpos[self._qpos[frozen]] = frozen_q[frozen]
        self._halt()
        return StepResult(collided, n)

    def step_velocity(self, v: np.ndarray, omega: np.ndarray, duration_s: float) -> StepResult:
        """Drive each agent at forward speed ``v`` (m/s) and turn rate ``omega`` (rad/s) for
        ``duration_s``; speeds are clipped to the agent's limits."""
        v = np.clip(np.asarray(v, float), -self.cfg.max_speed_mps, self.cfg.max_speed_mps)
        wmax = np.deg2rad(self.cfg.max_turn_rate_dps)
        omega = np.clip(np.asarray(omega, float), -wmax, wmax)
        collided = np.zeros(self.num_agents, dtype=bool)
        steps = max(1, int(round(duration_s / self.model.opt.timestep)))
        for _ in range(steps):
            yaw = self._state()[:, 2]
            limited, blocked = self._limit_to_static_obstacles(v.copy(), yaw)
            self._command(limited, omega, yaw)
            mujoco.mj_step(self.model, self.data)
            collided |= blocked | self._contacts()
        return StepResult(collided, steps)

    def _halt(self) -> None:
        """Zero commands and residual speeds between actions (the discrete actions are
        stop-and-go)."""
        if self.robot is None:
            self.data.ctrl[self._ctrl] = 0.0
            self.data.qvel[self._qvel] = 0.0
        else:
            for a in self.agents:
                self.data.ctrl[[a.left, a.right]] = 0.0
                self.data.qvel[a.dofs] = 0.0
        mujoco.mj_forward(self.model, self.data)
