"""N environments behind one Gymnasium-compatible API, rendered by spawned worker processes.

Envs are split into contiguous chunks, one per worker; each worker owns one EGL context and
renders its envs as tiles of one framebuffer (:mod:`mjnav.sim.render`) straight into shared
memory, so frames are never pickled. Workers are *spawned* (``fork`` after GL start-up hangs)
with ``LP_NUM_THREADS=0`` (llvmpipe rasterises in the calling thread: one process per core beat
llvmpipe's own threads here). ``num_workers=0`` runs everything in the calling process.

No autoreset: an episode ends when the caller says so (the task layer decides); partial resets
by index, as ``reset(options={"indices": [...]})``.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
import traceback
from multiprocessing import shared_memory
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from mjnav.categories import NUM_CATEGORIES
from mjnav.children import die_with_parent
from mjnav.errors import ConfigError, MjnavError
from mjnav.geometry import ACTION_NAMES, STOP
from mjnav.scene.loader import load_bundle
from mjnav.sim.envs import (
    EnvGroup,
    SimConfig,
    buffer_specs,
    check_actions,
    check_body,
    check_poses,
    check_velocity,
)


class WorkerError(MjnavError, RuntimeError):
    """A render worker crashed, failed or did not answer in time."""


# the usual cause of a worker dying while it starts: a script without a __main__ guard, which
# each spawned worker re-imports (and so tries to start workers of its own)
_START_UP_HINT = (
    '. Run from a script, the code that makes the env must sit under `if __name__ == "__main__":`'
    " (spawned workers import the script again), or use sim.num_workers=0 to render in this process"
)


def _worker_main(
    conn, scenes: list[str], cfg: SimConfig, shm_specs: dict, lo: int, hi: int, parent: int
) -> None:
    """A render worker: envs lo..hi-1 of the shared buffers."""
    die_with_parent(parent)
    blocks, buffers = [], {}
    try:
        for key, (name, shape, dtype) in shm_specs.items():
            shm = shared_memory.SharedMemory(name=name)
            blocks.append(shm)
            buffers[key] = np.ndarray(shape, dtype=dtype, buffer=shm.buf)[lo:hi]
        group = EnvGroup(scenes, cfg, buffers)
        group.open_renderers()
        conn.send(("ready", None))
        while True:
            cmd, args = conn.recv()
            if cmd == "close":
                break
            t0 = time.perf_counter()
            getattr(group, cmd)(*args)
            conn.send(("ok", time.perf_counter() - t0))
        group.close()
    except Exception as e:  # noqa: BLE001 - reported to the parent, which raises
        conn.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
    finally:
        del buffers
        for shm in blocks:
            shm.close()


class MjNavVectorEnv(gym.vector.VectorEnv):
    """``len(scenes)`` environments; ``scenes[i]`` is env i's bundle folder (repeat a path to put
    several agents in one house).

    Observations: dict of batch-first arrays — depth (N, H, W) float32 m (0: no valid return),
    semantic (N, H, W) uint8 category ids, instance (N, H, W) int32 object ids, rgb (N, H, W, 3)
    uint8 when ``"rgb" in cfg.modalities``, gps (N, 2) (forward, left) m and compass (N, 1) rad
    relative to the episode start. ``info`` has the true pose (N, 3), ``collided`` (N,) and K.

    ``copy=True`` (the default, as Gymnasium's vector envs): ``reset`` and ``step`` return new
    arrays, which later steps leave alone — keep them in a buffer, a dataset, a video.
    ``copy=False``: views of the shared buffers, overwritten by the next step (no copy; for
    loops that consume each step at once, as the evaluation engine and the data collector do).
    """

    metadata = {"autoreset_mode": AutoresetMode.DISABLED, "render_modes": []}

    def __init__(self, scenes: list[str | Path], cfg: SimConfig | None = None, copy: bool = True):
        if getattr(mp.current_process(), "_inheriting", False):
            # a spawned worker importing an unguarded script: stop it quietly, the parent
            # raises WorkerError with the fix (_START_UP_HINT)
            sys.stderr.write("mjnav: render worker stopped: the script has no __main__ guard\n")
            raise SystemExit(1)
        self.cfg = cfg or SimConfig()
        self.cfg.validate()
        self.copy = bool(copy)
        if not scenes:
            raise ConfigError("MjNavVectorEnv needs at least one scene")
        self.scenes = [str(s) for s in scenes]
        # load here to fail with the bundle's own message, not in a worker; kept to check poses
        self._bundles = {s: load_bundle(s) for s in dict.fromkeys(self.scenes)}
        for s, b in self._bundles.items():
            check_body(b, self.cfg.agent.body.radius_m, s)
        self.num_envs = len(self.scenes)
        self.K = self.cfg.agent.K
        self._define_spaces()
        self._specs = buffer_specs(self.num_envs, self.cfg)
        self._blocks: list[shared_memory.SharedMemory] = []
        self.buffers: dict[str, np.ndarray] = {}
        self.workers: list[tuple[mp.Process, object, int, int]] = []
        self.worker_seconds: dict[tuple[int, int], float] = {}  # time each worker spent working
        self.group: EnvGroup | None = None
        self.steps = np.zeros(self.num_envs, dtype=np.int64)
        self._closed = False
        if self.cfg.num_workers == 0:
            self.buffers = {k: np.zeros(shape, dtype) for k, (shape, dtype) in self._specs.items()}
            self.group = EnvGroup(self.scenes, self.cfg, self.buffers)
            self.group.open_renderers()
        else:
            self._start_workers()

    # -- set-up ------------------------------------------------------------------------------------
    def _define_spaces(self) -> None:
        h, w = self.cfg.agent.height, self.cfg.agent.width
        reach = max(
            float(np.hypot(*b.sem_spec.shape) * b.sem_spec.cell_m) for b in self._bundles.values()
        )
        single = {
            "depth": spaces.Box(0.0, self.cfg.agent.max_depth_m, (h, w), np.float32),
            "semantic": spaces.Box(0, NUM_CATEGORIES - 1, (h, w), np.uint8),
            "instance": spaces.Box(0, np.iinfo(np.int32).max, (h, w), np.int32),
            # displacement from the episode's start: within the largest house's diagonal
            "gps": spaces.Box(-reach, reach, (2,), np.float32),
            "compass": spaces.Box(-np.pi, np.pi, (1,), np.float32),
        }
        if "rgb" in self.cfg.modalities:
            single["rgb"] = spaces.Box(0, 255, (h, w, 3), np.uint8)
        self.single_observation_space = spaces.Dict(single)
        self.single_action_space = spaces.Discrete(len(ACTION_NAMES))
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)

    def _start_workers(self) -> None:
        shm_specs = {}
        for key, (shape, dtype) in self._specs.items():
            shm = shared_memory.SharedMemory(
                create=True, size=max(1, int(np.prod(shape)) * dtype.itemsize)
            )
            self._blocks.append(shm)
            self.buffers[key] = np.ndarray(shape, dtype=dtype, buffer=shm.buf)
            self.buffers[key][:] = 0
            shm_specs[key] = (shm.name, shape, dtype)
        n_workers = min(self.cfg.num_workers, self.num_envs)
        bounds = np.linspace(0, self.num_envs, n_workers + 1).round().astype(int)
        ctx = mp.get_context("spawn")
        saved = os.environ.get("LP_NUM_THREADS")
        os.environ["LP_NUM_THREADS"] = "0"  # inherited by the spawned workers
        try:
            for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
                parent, child = ctx.Pipe()
                proc = ctx.Process(
                    target=_worker_main,
                    args=(child, self.scenes[lo:hi], self.cfg, shm_specs, lo, hi, os.getpid()),
                    daemon=True,
                )
                proc.start()
                child.close()
                self.workers.append((proc, parent, int(lo), int(hi)))
        finally:
            if saved is None:
                os.environ.pop("LP_NUM_THREADS", None)
            else:
                os.environ["LP_NUM_THREADS"] = saved
        self._collect("start-up")

    def _collect(self, what: str) -> None:
        """Wait for every worker's answer; a dead or failing worker raises WorkerError."""
        for proc, conn, lo, hi in self.workers:
            try:
                answered = conn.poll(self.cfg.step_timeout_s)
                status, payload = conn.recv() if answered else (None, None)
            except (EOFError, OSError):  # the pipe closed or was reset: the worker is gone
                proc.join(timeout=1)
                raise WorkerError(
                    f"render worker for envs {lo}..{hi - 1} died during {what} (exit code "
                    f"{proc.exitcode}){_START_UP_HINT if what == 'start-up' else ''}"
                ) from None
            if not answered:
                state = "died" if not proc.is_alive() else "did not answer"
                raise WorkerError(
                    f"render worker for envs {lo}..{hi - 1} {state} during {what} (exit code "
                    f"{proc.exitcode}); raise sim.step_timeout_s if it is only slow"
                    + (_START_UP_HINT if what == "start-up" and state == "died" else "")
                )
            if status == "error":
                raise WorkerError(
                    f"render worker for envs {lo}..{hi - 1} failed during {what}: {payload}"
                )
            self.worker_seconds[(lo, hi)] = self.worker_seconds.get((lo, hi), 0.0) + (
                payload or 0.0
            )

    def _call(self, cmd: str, per_worker_args) -> None:
        if self._closed:
            raise MjnavError("the environment is closed")
        if self.group is not None:
            getattr(self.group, cmd)(*per_worker_args(0, self.num_envs))
            return
        for proc, conn, lo, hi in self.workers:
            try:
                conn.send((cmd, per_worker_args(lo, hi)))
            except (BrokenPipeError, EOFError, OSError):
                raise WorkerError(
                    f"render worker for envs {lo}..{hi - 1} died before {cmd} (exit code {proc.exitcode})"
                ) from None
        self._collect(cmd)

    # -- the API -----------------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset all envs, or ``options["indices"]``; ``options["poses"]`` (len(indices), 3)
        places them, else each starts at a random free pose drawn from its seeded generator."""
        options = options or {}
        indices = (
            np.arange(self.num_envs)
            if options.get("indices") is None
            else np.asarray(options["indices"], dtype=int)
        )
        if indices.size and (indices.min() < 0 or indices.max() >= self.num_envs):
            raise ConfigError(f"env index out of range 0..{self.num_envs - 1}: {indices.tolist()}")
        seeds = self._seeds(seed, indices)
        poses = options.get("poses")
        if poses is not None:
            poses = np.asarray(poses, float)
            if poses.shape != (len(indices), 3):
                raise ConfigError(
                    f"options['poses'] must have shape ({len(indices)}, 3), one x, y, yaw per env; got {poses.shape}"
                )
            check_poses(poses, indices, self.scenes, self._bundles)

        def args(lo: int, hi: int):
            mine = (indices >= lo) & (indices < hi)
            local = (indices[mine] - lo).tolist()
            return (
                local,
                [seeds[j] for j in np.nonzero(mine)[0]],
                None if poses is None else poses[mine],
            )

        self._call("reset", args)
        self.steps[indices] = 0
        return self._observations(), self._info()

    def _seeds(self, seed, indices: np.ndarray) -> list[int | None]:
        if seed is None:
            return [None] * len(indices)
        if isinstance(seed, int | np.integer):
            return [int(seed) * 100_003 + int(i) for i in indices]
        if len(seed) != len(indices):
            raise ConfigError(f"{len(seed)} seeds for {len(indices)} envs")
        return [int(s) for s in seed]

    def step(self, actions):
        actions = check_actions(actions, self.num_envs)
        self._call("step", lambda lo, hi: (actions[lo:hi],))
        self.steps += 1
        terminated = actions == STOP
        truncated = self.steps >= self.cfg.max_episode_steps
        return self._observations(), np.zeros(self.num_envs), terminated, truncated, self._info()

    def copy_envs(self, src, dst) -> None:
        """Env ``dst[j]`` becomes a copy of env ``src[j]`` of the same house (and render worker):
        its agent's physical state, episode start, noise state, step count and current
        observations; from here on it evolves as ``src[j]`` would under the same actions (the
        evaluation runs an episode's two stop modes as one until they part)."""
        src, dst = np.asarray(src, dtype=int), np.asarray(dst, dtype=int)
        if src.shape != dst.shape or src.ndim != 1:
            raise ConfigError(
                f"copy_envs: src and dst must be equal-length lists, got {src}, {dst}"
            )
        both = np.concatenate([src, dst])
        if both.size and (both.min() < 0 or both.max() >= self.num_envs):
            raise ConfigError(f"env index out of range 0..{self.num_envs - 1}: {both.tolist()}")
        if self.group is None:
            for s_, d in zip(src, dst, strict=True):
                if not any(lo <= s_ < hi and lo <= d < hi for _, _, lo, hi in self.workers):
                    raise ConfigError(
                        f"copy_envs: env {s_} and env {d} are rendered by different workers; "
                        "use sim.num_workers=0 or copy within a worker's envs"
                    )

        def args(lo: int, hi: int):
            mine = (src >= lo) & (src < hi)
            return ((src[mine] - lo).tolist(), (dst[mine] - lo).tolist())

        self._call("copy_envs", args)
        self.steps[dst] = self.steps[src]

    def set_idle(self, indices, idle: bool = True) -> None:
        """Envs whose observations nobody reads: not rendered until reset, copied into, or set
        busy again (``idle=False``); their observation rows keep the last images."""
        indices = np.asarray(indices, dtype=int)

        def args(lo: int, hi: int):
            return ((indices[(indices >= lo) & (indices < hi)] - lo).tolist(), idle)

        self._call("set_idle", args)

    def step_velocity(self, v, omega, duration_s: float):
        """Continuous control: forward speed ``v`` (N,) m/s, turn rate ``omega`` (N,) rad/s for
        ``duration_s`` seconds."""
        v, omega, duration_s = check_velocity(v, omega, duration_s, self.num_envs)
        self._call("step_velocity", lambda lo, hi: (v[lo:hi], omega[lo:hi], duration_s))
        return self._observations(), self._info()

    def render(self) -> dict[str, np.ndarray]:
        """Render the current state again (no physics step); returns the observations."""
        self._call("observe", lambda lo, hi: ())
        return self._observations()

    def _observations(self) -> dict[str, np.ndarray]:
        keys = ["depth", "semantic", "instance", "gps", "compass"] + (
            ["rgb"] if "rgb" in self.buffers else []
        )
        return {k: self._out(self.buffers[k]) for k in keys}

    def _out(self, a: np.ndarray) -> np.ndarray:
        return a.copy() if self.copy else a

    def _info(self) -> dict:
        b = self.buffers
        out = {k: self._out(b[k]) for k in ("pose", "collided")}
        return out | {"K": self._out(self.K)}

    def close(self, **kwargs) -> None:
        if self._closed:
            return
        self._closed = True
        if self.group is not None:
            self.group.close()
        for _, conn, _, _ in self.workers:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for proc, conn, _, _ in self.workers:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
            conn.close()
        self.buffers = {}
        for shm in self._blocks:
            shm.close()
            shm.unlink()
        self._blocks = []

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


class MjNavEnv(gym.Env):
    """One environment: the N = 1 case of :class:`MjNavVectorEnv`, rendered in this process."""

    metadata = {"render_modes": []}

    def __init__(self, scene: str | Path, cfg: SimConfig | None = None, copy: bool = True):
        cfg = cfg or SimConfig()
        cfg.num_workers = 0
        self.vec = MjNavVectorEnv([scene], cfg, copy=copy)
        self.observation_space = self.vec.single_observation_space
        self.action_space = self.vec.single_action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        opts = dict(options or {})
        if "pose" in opts:
            opts["poses"] = [opts.pop("pose")]
        obs, info = self.vec.reset(
            seed=None if seed is None else [seed], options={**opts, "indices": [0]}
        )
        return _first(obs), _first(info)

    def step(self, action):
        obs, r, term, trunc, info = self.vec.step(np.array([action]))
        return _first(obs), float(r[0]), bool(term[0]), bool(trunc[0]), _first(info)

    def close(self) -> None:
        self.vec.close()


def _first(d: dict) -> dict:
    return {k: (v if k == "K" else v[0]) for k, v in d.items()}
