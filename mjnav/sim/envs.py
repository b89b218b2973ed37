"""Groups of environments that share worlds, stepping and rendering into caller-owned buffers.

An :class:`EnvGroup` holds the envs of one process (the main one, or a spawned render worker):
envs in the same scene share one :class:`~mjnav.sim.world.World` (one physics model, one
renderer, agents invisible to each other). Observations go straight into the buffers it is given
(views of shared memory in workers), batch-first.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from mjnav.errors import ConfigError
from mjnav.geometry import ACTION_NAMES, wrap_angle
from mjnav.scene.grids import main_component
from mjnav.scene.loader import load_bundle
from mjnav.sim.agent import AgentConfig
from mjnav.sim.render import build_renderer
from mjnav.sim.world import World

MODALITIES = ("depth", "semantic", "rgb")


@dataclass
class NoiseConfig:
    """Sensor and actuation noise, all off by default as in the thesis. Standard deviations."""

    actuation_frac: float = 0.0  # of the nominal move / turn
    depth_frac: float = 0.0  # multiplicative, per pixel
    gps_m: float = 0.0
    compass_deg: float = 0.0


@dataclass
class SimConfig:
    """Schema of ``conf/sim/default.yaml``."""

    agent: AgentConfig = field(default_factory=AgentConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    modalities: list[str] = field(default_factory=lambda: ["depth", "semantic"])
    num_workers: int = 2  # spawned render processes; 0 renders in the calling process
    cull: bool = True  # draw only what each camera's room and heading can see
    max_episode_steps: int = 500
    start_clearance_m: float = 0.25  # random starts keep this much free space around the agent
    step_timeout_s: float = 120.0

    def validate(self) -> None:
        self.agent.validate()
        unknown = set(self.modalities) - set(MODALITIES)
        if unknown or "depth" not in self.modalities:
            raise ConfigError(
                f"sim.modalities={list(self.modalities)}: allowed are {', '.join(MODALITIES)}, and depth "
                "is always rendered (it comes with the segmentation pass)"
            )
        if self.num_workers < 0:
            raise ConfigError(f"sim.num_workers={self.num_workers} must be >= 0")


def buffer_specs(num_envs: int, cfg: SimConfig) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Shapes and dtypes of the batch-first observation buffers."""
    h, w = cfg.agent.height, cfg.agent.width
    specs = {
        "depth": ((num_envs, h, w), np.dtype(np.float32)),
        "semantic": ((num_envs, h, w), np.dtype(np.uint8)),
        "instance": ((num_envs, h, w), np.dtype(np.int32)),
        "pose": ((num_envs, 3), np.dtype(np.float64)),
        "gps": ((num_envs, 2), np.dtype(np.float32)),
        "compass": ((num_envs, 1), np.dtype(np.float32)),
        "collided": ((num_envs,), np.dtype(bool)),
    }
    if "rgb" in cfg.modalities:
        specs["rgb"] = ((num_envs, h, w, 3), np.dtype(np.uint8))
    return specs


def check_actions(actions: np.ndarray, num_envs: int) -> np.ndarray:
    """(N,) int actions, or a ConfigError naming the bad value and what is allowed."""
    a = np.asarray(actions)
    if a.shape != (num_envs,):
        raise ConfigError(f"actions must have shape ({num_envs},), one per env; got {a.shape}")
    if not np.issubdtype(a.dtype, np.integer):
        raise ConfigError(
            f"actions must be integers 0..3 ({', '.join(ACTION_NAMES)}); got dtype {a.dtype}"
        )
    bad = a[(a < 0) | (a >= len(ACTION_NAMES))]
    if bad.size:
        allowed = ", ".join(f"{i}={n}" for i, n in enumerate(ACTION_NAMES))
        raise ConfigError(f"unknown action {int(bad[0])}; allowed: {allowed}")
    return a.astype(np.int64)


def check_velocity(
    v: np.ndarray, omega: np.ndarray, duration_s: float, num_envs: int
) -> tuple[np.ndarray, np.ndarray, float]:
    """(N,) finite speeds and a finite positive duration, or a ConfigError (a ValueError) that
    names the env and the value."""
    v, omega = np.asarray(v, float), np.asarray(omega, float)
    if v.shape != (num_envs,) or omega.shape != (num_envs,):
        raise ConfigError(
            f"v and omega must have shape ({num_envs},); got {v.shape}, {omega.shape}"
        )
    for name, x in (("v", v), ("omega", omega)):
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise ConfigError(
                f"step_velocity: {name} of env {int(bad[0])} is {x[bad[0]]}; speeds must be finite"
            )
    duration = float(duration_s)
    if not np.isfinite(duration) or duration <= 0:
        raise ConfigError(f"step_velocity: duration_s={duration_s} must be a finite number > 0")
    return v, omega, duration


def check_body(bundle, radius_m: float, scene: str) -> None:
    """Refuse a bundle whose navigation grid was made for another body: its free space, view
    points and episodes assume the recorded ``agent_radius_m``."""
    recorded = bundle.manifest.get("grids", {}).get("agent_radius_m")
    if recorded is not None and abs(float(recorded) - radius_m) > 1e-6:
        raise ConfigError(
            f"{scene}: the bundle's navigation grid was made for an agent of radius "
            f"{float(recorded):.3f} m, the simulator's agent has sim.agent.body.radius_m={radius_m:.3f}; "
            f"set sim.agent.body.radius_m={float(recorded):g} or regenerate the scene with "
            f"bundle.body.radius_m={radius_m:g}"
        )


def check_poses(poses: np.ndarray, envs: np.ndarray, scenes: list[str], bundles: dict) -> None:
    """Refuse reset poses (x, y, yaw) that are not finite or whose cell is not navigable in the
    env's bundle (off the map, or where the agent's body would overlap an obstacle), naming the
    env and the pose."""
    for (x, y, yaw), env in zip(poses, envs, strict=True):
        if not np.all(np.isfinite([x, y, yaw])):
            raise ConfigError(
                f"reset pose of env {int(env)} is ({x}, {y}, {yaw}); it must be finite"
            )
        b = bundles[scenes[int(env)]]
        r, c = b.nav_spec.to_cell(np.array([x, y]))
        rows, cols = b.navigation.shape
        if not (0 <= r < rows and 0 <= c < cols):
            raise ConfigError(
                f"reset pose of env {int(env)}: ({x:.3f}, {y:.3f}) lies off {b.path.name}'s map"
            )
        if not b.navigation[r, c]:
            raise ConfigError(
                f"reset pose of env {int(env)}: ({x:.3f}, {y:.3f}) is not free in {b.path.name} "
                f"(an agent of radius {b.manifest['grids']['agent_radius_m']:.2f} m would overlap "
                "an obstacle there); "
                "pick a navigable cell of its navigation grid"
            )


class EnvGroup:
    """Envs ``scenes[i]`` (bundle paths) of one process, writing into ``buffers`` (arrays with a
    leading axis of len(scenes))."""

    def __init__(self, scenes: list[str], cfg: SimConfig, buffers: dict[str, np.ndarray]):
        cfg.validate()
        self.cfg, self.buffers, self.n = cfg, buffers, len(scenes)
        self.worlds: list[World] = []
        self.renderers = []
        self.slots: list[tuple[int, int]] = []  # env → (world, agent)
        by_scene: dict[str, list[int]] = {}
        for i, s in enumerate(scenes):
            by_scene.setdefault(str(s), []).append(i)
        self.slots = [(0, 0)] * self.n
        for w, (scene, envs) in enumerate(by_scene.items()):
            world = World(load_bundle(scene), len(envs), cfg.agent)
            self.worlds.append(world)
            for a, env in enumerate(envs):
                self.slots[env] = (w, a)
        self.env_of = [
            [e for e in range(self.n) if self.slots[e][0] == w] for w in range(len(self.worlds))
        ]
        self.start = np.zeros((self.n, 3))
        self.rngs = [np.random.default_rng(i) for i in range(self.n)]
        self.idle = np.zeros(self.n, bool)  # envs not rendered (set_idle), until reset or copied
        self._starts = [self._start_cells(w) for w in self.worlds]

    def open_renderers(self) -> None:
        """Create the GL context and renderers (in the process that will render)."""
        cfg = self.cfg.agent
        for world in self.worlds:
            cams = [a.camera for a in world.agents]
            self.renderers.append(
                build_renderer(world, cams, cfg.width, cfg.height, cull=self.cfg.cull)
            )

    def _start_cells(self, world: World) -> np.ndarray:
        """World x, y of navigable cells with ``start_clearance_m`` of free space, in the main
        connected component."""
        b = world.bundle
        main = main_component(b.navigation)
        clear = ndimage.distance_transform_edt(main) * b.nav_spec.cell_m
        cells = np.argwhere(main & (clear >= self.cfg.start_clearance_m))
        if len(cells) == 0:
            raise ConfigError(f"{b.path}: no free space to start an agent in")
        return b.nav_spec.to_world(cells)

    # -- episode control -------------------------------------------------------------------------
    def reset(self, envs: list[int], seeds: list[int | None], poses: np.ndarray | None) -> None:
        for j, env in enumerate(envs):
            if seeds[j] is not None:
                self.rngs[env] = np.random.default_rng(seeds[j])
            w, a = self.slots[env]
            if poses is not None:
                x, y, yaw = poses[j]
            else:
                cells = self._starts[w]
                x, y = cells[self.rngs[env].integers(len(cells))]
                yaw = self.rngs[env].uniform(-np.pi, np.pi)
            self.worlds[w].set_pose(a, float(x), float(y), float(yaw))
            self.start[env] = (x, y, yaw)
        self.idle[envs] = False
        self.buffers["collided"][envs] = False
        self.observe()

    def copy_envs(self, src: list[int], dst: list[int]) -> None:
        """Env ``dst[j]`` becomes a copy of env ``src[j]`` (the same house): the agent's physical
        state, the episode's start (GPS and compass go on from it), the noise generator's state
        and the current observations. From here on it evolves as ``src[j]`` would under the
        same actions."""
        for s_, d in zip(src, dst, strict=True):
            (ws, a_s), (wd, a_d) = self.slots[s_], self.slots[d]
            if ws != wd:
                raise ConfigError(
                    f"copy_envs: env {s_} and env {d} are in different houses; an env can only "
                    "take the state of an env of its own house"
                )
            self.worlds[ws].copy_agent(a_s, a_d)
            self.start[d] = self.start[s_]
            self.rngs[d] = copy.deepcopy(self.rngs[s_])
            self.idle[d] = False
            for buf in self.buffers.values():
                buf[d] = buf[s_]

    def set_idle(self, envs: list[int], idle: bool = True) -> None:
        """Envs whose observations nobody reads (``idle``): not rendered until they are reset,
        copied into or set busy again; their buffers keep the last images."""
        self.idle[envs] = idle

    def step(self, actions: np.ndarray) -> None:
        noise = self.cfg.noise.actuation_frac
        for w, world in enumerate(self.worlds):
            envs = self.env_of[w]
            acts = actions[envs]
            dist = turn = None
            if noise > 0:
                scale = np.array([1 + noise * self.rngs[e].standard_normal() for e in envs])
                dist = self.cfg.agent.forward_m * scale
                turn = np.deg2rad(self.cfg.agent.turn_deg) * scale
            result = world.step_actions(acts, dist, turn)
            self.buffers["collided"][envs] = result.collided
        self.observe()

    def step_velocity(self, v: np.ndarray, omega: np.ndarray, duration_s: float) -> None:
        for w, world in enumerate(self.worlds):
            envs = self.env_of[w]
            self.buffers["collided"][envs] = world.step_velocity(
                v[envs], omega[envs], duration_s
            ).collided
        self.observe()

    # -- observations ----------------------------------------------------------------------------
    def observe(self) -> None:
        b = self.buffers
        for w, world in enumerate(self.worlds):
            envs = self.env_of[w]
            poses = world.poses
            b["pose"][envs] = poses
            gps, compass = self._gps_compass(envs, poses)
            b["gps"][envs], b["compass"][envs] = gps, compass
            if not self.renderers:
                continue
            names = ["depth", "instance", "semantic"] + (["rgb"] if "rgb" in b else [])
            contiguous = envs == list(range(envs[0], envs[-1] + 1))
            idx = slice(envs[0], envs[-1] + 1) if contiguous else envs
            out = {k: b[k][idx] if contiguous else np.empty_like(b[k][idx]) for k in names}
            self.renderers[w].render(
                world.data,
                poses,
                out["depth"],
                out["instance"],
                out["semantic"],
                out.get("rgb"),
                skip=self.idle[envs],
            )
            self._finish_depth(envs, out["depth"])
            if not contiguous:  # scenes interleaved across envs: scatter
                for k in names:
                    b[k][envs] = out[k]

    def _gps_compass(self, envs: list[int], poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Noiseless (unless configured) GPS + compass relative to each episode's start: GPS is
        (forward, left) of the start pose in metres, compass the heading change in radians."""
        start = self.start[envs]
        d = poses[:, :2] - start[:, :2]
        c, s = np.cos(start[:, 2]), np.sin(start[:, 2])
        gps = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], 1)
        compass = wrap_angle(poses[:, 2] - start[:, 2])[:, None]
        n = self.cfg.noise
        if n.gps_m > 0 or n.compass_deg > 0:
            gps = (
                gps + np.stack([self.rngs[e].normal(0, n.gps_m, 2) for e in envs])
                if n.gps_m > 0
                else gps
            )
            if n.compass_deg > 0:
                compass = compass + np.deg2rad(n.compass_deg) * np.array(
                    [[self.rngs[e].standard_normal()] for e in envs]
                )
        return gps, compass

    def _finish_depth(self, envs: list[int], depth: np.ndarray) -> None:
        """Range limits (outside → 0, the one invalid value) and optional noise."""
        cfg, n = self.cfg.agent, self.cfg.noise
        if n.depth_frac > 0:
            for j, e in enumerate(envs):
                depth[j] *= 1 + n.depth_frac * self.rngs[e].standard_normal(depth[j].shape).astype(
                    np.float32
                )
        depth[(depth < cfg.min_depth_m) | (depth > cfg.max_depth_m)] = 0.0

    def close(self) -> None:
        for r in self.renderers:
            r.close()
        self.renderers = []
