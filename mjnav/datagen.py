"""Map-prediction training data: windows of consecutive agent steps in HDF5.

``sampling=goal_paths`` (default, L2M's protocol): per house, many shortest paths from random
starts to object goals (an instance of a category drawn uniformly among the house's categories;
``explore_paths`` of them to random free cells instead), planned on the navigation grid with the
agent's own moves (``sim.agent.forward_m``, ``sim.agent.turn_deg``: 30° is L2M's), with random
turns at ``explore_prob``; one random window of ``window`` steps is cut from each path of
``min_path_steps``–``max_path_steps`` steps, and the window is driven in the simulator
(``envs_per_house`` agents at once in one world) from the window's first pose.
With ``history=true`` the steps of the path before the window are driven and stored too (from
the path's start, in a reset of their own, so the window's own steps are those of the same
seed without it): L2M's inputs accumulate every view since the path's start
(``get_acc_proj_grid`` over the truncated episode), not only the window's.
``sampling=walk`` is mjnav's earlier protocol (one agent per house, consecutive windows of one
long walk to random goals), kept to reproduce the weights trained on it.

File layout (the seam to ``mapping.dataset``; plain arrays, no learning here)::

    /depth      (N, T, H, W) float16   metres, 0 = invalid
    /semantic   (N, T, H, W) uint8     category ids of the segmentation
    /rgb        (N, T, H, W, 3) uint8  only with ``rgb=true`` (for a learned segmenter)
    /pose       (N, T, 3) float32      x, y, yaw in the house
    /gt_semantic  (N, T, S, S) uint8   ground-truth egocentric crop (0.1 m cells, agent at the
    /gt_occupancy (N, T, S, S) uint8   centre facing up): categories; unknown/occupied/free
    /history_depth, /history_semantic, /history_rgb, /history_pose (N, L, …) with
    /history_len (N,) int16 — only with ``history=true``: the first history_len of the L =
    max_path_steps + 1 - window slots are the path's steps before the window (zero padding after)
    attrs: K (3, 3), crop_size, crop_cell_m, num_classes, window, scenes, config (json), versions

Writing is resumable and atomic: the file records which houses are done, and it is only ever
replaced whole (each house is appended to a copy that is renamed over it), so a run killed at
any moment leaves the last complete file.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

import h5py
import numpy as np
from tqdm import tqdm

from mjnav.categories import NUM_CATEGORIES, VOID, occupancy_crop
from mjnav.errors import ConfigError
from mjnav.files import OutputLock
from mjnav.geometry import (
    MOVE_FORWARD,
    TURN_LEFT,
    TURN_RIGHT,
    wrap_angle,
)
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate_houses
from mjnav.scene.grids import main_component
from mjnav.scene.house import HouseConfig
from mjnav.scene.loader import SceneBundle, load_bundle
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv
from mjnav.steer import TurnGuard, pursue, toward_minimum
from mjnav.task.geodesic import geodesic_field

FORMAT = 1


@dataclass
class CollectConfig:
    """Schema of ``conf/collect_map_data.yaml``."""

    split: str = "train"
    num_houses: int = 4
    scenes: list[str] = field(default_factory=list)  # bundle folders; empty: the split's houses
    house_size: str = "large"  # of the split's houses (mjnav.scene.house.SIZE_PRESETS)
    windows_per_house: int = 16
    window: int = 10  # steps per window (thesis table A.2: episode length 10)
    crop_size: int = 64
    crop_cell_m: float = 0.1
    explore_prob: float = 0.15  # chance of a random turn instead of following the path
    sampling: str = "goal_paths"  # goal_paths (L2M's) | walk (mjnav's earlier protocol)
    min_path_steps: int = 11  # goal_paths: paths shorter than this are not used (L2M: 11-50)
    max_path_steps: int = 50
    explore_paths: float = 0.2  # goal_paths: share of paths to a random free cell, not an object
    envs_per_house: int = 8  # goal_paths: agents driven at once in one world
    # goal_paths: also drive and store the path's steps before each window (L2M's inputs)
    history: bool = False
    shard: int = 0  # this job collects the houses i with i % num_shards == shard
    num_shards: int = 1
    rgb: bool = False
    seed: int = 0
    progress: bool = True
    output: str = "outputs/map_data/train.h5"
    sim: SimConfig = field(default_factory=lambda: SimConfig(num_workers=0))


def semantic_crop(bundle: SceneBundle, pose: np.ndarray, size: int, cell_m: float) -> np.ndarray:
    """(S, S) categories of the bundle's semantic grid around ``pose``, agent at the centre
    facing up; void outside the grid (:meth:`~mjnav.geometry.GridFrame.egocentric_crop`)."""
    grid = np.asarray(bundle.semantic, dtype=np.uint8)
    return bundle.sem_spec.egocentric_crop(grid, pose, size, cell_m, VOID)


class PathFollower:
    """Turns a geodesic field into discrete actions: face the steepest descent a short way
    ahead, then move forward; with ``explore_prob`` a random turn instead."""

    def __init__(self, bundle: SceneBundle, rng: np.random.Generator, explore_prob: float):
        self.bundle, self.rng, self.explore = bundle, rng, explore_prob
        self.field: np.ndarray | None = None

    def new_goal(self) -> None:
        nav = self.bundle.navigation
        cells = np.flatnonzero(nav)
        self.field = geodesic_field(
            nav, cells[self.rng.integers(len(cells))], self.bundle.nav_spec.cell_m
        )

    def act(self, pose: np.ndarray, collided: bool) -> int:
        if self.field is None or collided and self.rng.random() < 0.5:
            self.new_goal()
        if self.rng.random() < self.explore:
            return int(self.rng.choice([TURN_LEFT, TURN_RIGHT]))
        spec = self.bundle.nav_spec
        r, c = spec.to_cell(pose[:2])
        win = 6
        r0, c0 = max(r - win, 0), max(c - win, 0)
        patch = self.field[r0 : r + win + 1, c0 : c + win + 1]
        if (
            patch.size == 0
            or not np.isfinite(patch).any()
            or self.field[min(max(r, 0), spec.shape[0] - 1), min(max(c, 0), spec.shape[1] - 1)]
            < 0.3
        ):
            self.new_goal()
            return int(self.rng.choice([TURN_LEFT, TURN_RIGHT]))
        position = ((pose[:2] - spec.origin) / spec.cell_m - 0.5)[::-1]  # (row, col), fractional
        return toward_minimum(self.field, position, float(pose[2]), win, np.deg2rad(12))


class GoalPaths:
    """Shortest paths to goals on a house's navigation grid, in the agent's discrete moves, and
    random windows cut from them (``sampling=goal_paths``)."""

    def __init__(self, bundle: SceneBundle, cfg: CollectConfig, rng: np.random.Generator):
        self.bundle, self.cfg, self.rng = bundle, cfg, rng
        self.spec = bundle.nav_spec
        self.nav = main_component(bundle.navigation)
        self.free = np.flatnonzero(self.nav)
        if not len(self.free):
            raise ConfigError(f"{bundle.path}: no navigable cell to collect map data in")
        by_category: dict[int, list[np.ndarray]] = {}
        for oid in np.unique(bundle.view_point_object_ids):
            cells = bundle.view_point_cells_of(int(oid))
            cells = cells[self.nav.flat[cells]]
            if len(cells):
                by_category.setdefault(int(bundle.object_category_id[oid]), []).append(cells)
        self.goals = [by_category[c] for c in sorted(by_category)]
        self.fields: dict[tuple, np.ndarray] = {}
        agent = cfg.sim.agent
        self.step_cells = agent.forward_m / self.spec.cell_m
        self.turn = np.deg2rad(agent.turn_deg)
        self.tolerance = max(np.deg2rad(12.0), 0.75 * self.turn)
        self.spin = int(np.ceil(2 * np.pi / self.turn))  # turns in a full turn on the spot

    def _goal(self) -> tuple[tuple, np.ndarray]:
        """A goal (key, field): an instance of a random category, or a random free cell."""
        if not self.goals or self.rng.random() < self.cfg.explore_paths:
            cell = int(self.free[self.rng.integers(len(self.free))])
            key, cells = ("cell", cell), np.array([cell])
        else:
            category = int(self.rng.integers(len(self.goals)))
            k = int(self.rng.integers(len(self.goals[category])))
            key, cells = ("object", category, k), self.goals[category][k]
        if key not in self.fields:
            if len(self.fields) > 64:
                self.fields.clear()
            self.fields[key] = geodesic_field(self.nav, cells, self.spec.cell_m)
        return key, self.fields[key]

    def path(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(poses (P, 3) x, y, yaw; actions (P - 1,)) of one path, or None when the draw gave
        no usable start."""
        cfg = self.cfg
        _, field = self._goal()
        reach = 0.5 * cfg.max_path_steps * cfg.sim.agent.forward_m  # turns take steps too
        d = field.flat[self.free]
        ok = self.free[np.isfinite(d) & (d > 2 * cfg.sim.agent.forward_m) & (d < reach)]
        if not len(ok):
            return None
        cell = np.unravel_index(int(ok[self.rng.integers(len(ok))]), self.spec.shape)
        pos = np.array(cell, float)  # (row, col) of the cell centre
        yaw = float(self.rng.uniform(-np.pi, np.pi))
        poses, actions, guard = [(pos.copy(), yaw)], [], TurnGuard(max_flips=1)
        for _ in range(cfg.max_path_steps):
            r, c = int(round(pos[0])), int(round(pos[1]))
            if field[r, c] <= 0.5 * cfg.sim.agent.forward_m:  # at the goal
                break
            if len(actions) >= self.spin and MOVE_FORWARD not in actions[-self.spin :]:
                break  # a full turn on the spot: the follower found no way on
            action = pursue(
                field, self.nav, pos, yaw, 10.0, self.tolerance, self.step_cells, self.turn
            )
            if action is None:
                break
            action = guard(action)  # never back and forth between two headings
            if self.rng.random() < cfg.explore_prob:
                action = int(self.rng.choice((TURN_LEFT, TURN_RIGHT)))
                guard.forget()
            if action == MOVE_FORWARD:
                pos = pos + self.step_cells * np.array([np.sin(yaw), np.cos(yaw)])
            else:
                yaw = float(wrap_angle(yaw + (self.turn if action == TURN_LEFT else -self.turn)))
            poses.append((pos.copy(), yaw))
            actions.append(action)
        if len(actions) < cfg.min_path_steps or len(actions) + 1 < cfg.window:
            return None
        rc = np.array([p for p, _ in poses])
        xy = self.spec.origin + (rc[:, ::-1] + 0.5) * self.spec.cell_m
        return np.column_stack([xy, [y for _, y in poses]]), np.array(actions, dtype=np.int64)

    def window(self, tries: int = 50) -> tuple[np.ndarray, np.ndarray]:
        """(first pose (3,), the window's ``window - 1`` actions) of a random window of a path."""
        return self.window_with_history(tries)[:2]

    def window_with_history(
        self, tries: int = 50
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`window` and what comes before it on its path: (first pose, window actions,
        the path's first pose, the actions from there to the window's first pose). The same
        draws as :meth:`window`."""
        for _ in range(tries):
            drawn = self.path()
            if drawn is None:
                continue
            poses, actions = drawn
            start = int(self.rng.integers(len(poses) - self.cfg.window + 1))
            r, c = self.spec.to_cell(poses[start, :2])
            if not self.nav[r, c]:  # (the follower's last resort can cut a corner)
                continue
            window = actions[start : start + self.cfg.window - 1]
            return poses[start], window, poses[0], actions[:start]
        raise ConfigError(
            f"{self.bundle.path}: no path of {self.cfg.min_path_steps}-{self.cfg.max_path_steps} "
            f"steps in {tries} draws; lower min_path_steps or check the house's navigation grid"
        )


def _step_fields(cfg: CollectConfig) -> dict[str, tuple[tuple, type]]:
    """Shape and dtype of one step of each observation field a window (and its history)
    records."""
    h, w = cfg.sim.agent.height, cfg.sim.agent.width
    fields = {
        "depth": ((h, w), np.float16),
        "semantic": ((h, w), np.uint8),
        "pose": ((3,), np.float32),
    }
    if cfg.rgb:
        fields["rgb"] = ((h, w, 3), np.uint8)
    return fields


def _datasets(f: h5py.File, cfg: CollectConfig) -> None:
    t, s, steps = cfg.window, cfg.crop_size, _step_fields(cfg)
    specs = {k: ((t, *shape), dtype) for k, (shape, dtype) in steps.items()}
    specs |= {"gt_semantic": ((t, s, s), np.uint8), "gt_occupancy": ((t, s, s), np.uint8)}
    if cfg.history:
        n = history_slots(cfg)
        specs |= {f"history_{k}": ((n, *shape), dtype) for k, (shape, dtype) in steps.items()}
        specs["history_len"] = ((), np.int16)
    for name, (shape, dtype) in specs.items():
        if name not in f:
            f.create_dataset(
                name,
                shape=(0, *shape),
                maxshape=(None, *shape),
                dtype=dtype,
                chunks=(1, *shape),
                compression="gzip",
                compression_opts=4,
                shuffle=True,
            )


def _append(f: h5py.File, name: str, rows: np.ndarray) -> None:
    d = f[name]
    n = d.shape[0]
    d.resize(n + len(rows), axis=0)
    d[n:] = rows


def _sim_config(cfg: CollectConfig) -> SimConfig:
    return SimConfig(
        **{**vars(cfg.sim), "modalities": ["depth", "semantic"] + (["rgb"] if cfg.rgb else [])}
    )


def _record(
    window: dict, bundle: SceneBundle, obs: dict, pose: np.ndarray, j: int, cfg, gt: bool = True
) -> None:
    """Env ``j``'s step into ``window``'s lists; ``gt=False``: no ground-truth crops (a
    history step, which only feeds the inputs)."""
    window["depth"].append(obs["depth"][j].astype(np.float16))
    window["semantic"].append(obs["semantic"][j].copy())
    window["pose"].append(pose.astype(np.float32))
    if gt:
        sem = semantic_crop(bundle, pose, cfg.crop_size, cfg.crop_cell_m)
        window["gt_semantic"].append(sem)
        window["gt_occupancy"].append(occupancy_crop(sem))
    if cfg.rgb:
        window["rgb"].append(obs["rgb"][j].copy())


FIELDS = ("depth", "semantic", "pose", "gt_semantic", "gt_occupancy", "rgb")
HISTORY = ("history_depth", "history_semantic", "history_pose", "history_len", "history_rgb")
# the per-window fields of a file, in order (merging and subsets copy each)
ALL_FIELDS = FIELDS + HISTORY


def history_slots(cfg: CollectConfig) -> int:
    """Steps a window's history can hold: a path of ``max_path_steps`` actions has that many
    + 1 poses, of which ``window`` are the window's."""
    return max(1, cfg.max_path_steps + 1 - cfg.window)


def _stack_into(out: dict[str, list], window: dict[str, list]) -> None:
    """One window's steps, stacked, appended to ``out`` (fields it recorded only)."""
    for k, v in window.items():
        if v:
            out[k].append(np.stack(v))


def collect_house(
    bundle_path: Path, cfg: CollectConfig, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """``windows_per_house`` windows of ``window`` steps in one house."""
    if cfg.sampling == "goal_paths":
        return _collect_goal_paths(bundle_path, cfg, rng)
    bundle = load_bundle(bundle_path)
    env = MjNavVectorEnv([bundle_path], _sim_config(cfg), copy=False)
    follower = PathFollower(bundle, rng, cfg.explore_prob)
    out: dict[str, list] = {k: [] for k in FIELDS}
    try:
        obs, info = env.reset(seed=int(rng.integers(1 << 31)))
        collided = False
        for _ in range(cfg.windows_per_house):
            window: dict[str, list] = {k: [] for k in out}
            for _ in range(cfg.window):
                pose = info["pose"][0].copy()
                _record(window, bundle, obs, pose, 0, cfg)
                action = follower.act(pose, collided)
                obs, _, _, _, info = env.step(np.array([action]))
                collided = bool(info["collided"][0])
            _stack_into(out, window)
    finally:
        env.close()
    return {k: np.stack(v) for k, v in out.items() if v}


def _collect_goal_paths(
    bundle_path: Path, cfg: CollectConfig, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Windows cut from shortest paths to goals, ``envs_per_house`` driven at once."""
    bundle = load_bundle(bundle_path)
    paths = GoalPaths(bundle, cfg, rng)
    plans = [paths.window_with_history() for _ in range(cfg.windows_per_house)]
    n_env = max(1, min(cfg.envs_per_house, len(plans)))
    env = MjNavVectorEnv([bundle_path] * n_env, _sim_config(cfg), copy=False)
    out: dict[str, list] = {k: [] for k in ALL_FIELDS}
    try:
        for a in range(0, len(plans), n_env):
            chunk = plans[a : a + n_env]
            idx = list(range(len(chunk)))
            seeds = [int(rng.integers(1 << 31)) for _ in idx]
            if cfg.history:  # the path's steps before each window, in a reset of their own
                before = _drive(env, bundle, [(p[2], p[3]) for p in chunk], seeds, cfg, gt=False)
                _append_histories(out, before, cfg)
            for w in _drive(env, bundle, [(p[0], p[1]) for p in chunk], seeds, cfg):
                _stack_into(out, w)
    finally:
        env.close()
    return {k: np.stack(v) for k, v in out.items() if v}


def _drive(env, bundle, plans, seeds, cfg, gt: bool = True) -> list[dict[str, list]]:
    """Drive ``plans`` — (first pose, actions) per env, ``len(actions) + 1`` steps each — at once
    from a reset with ``seeds``; each env's recorded steps (:func:`_record`). Envs whose plan
    has ended stop (no move) while the others go on."""
    lengths = [len(acts) + 1 for _, acts in plans]
    records = [{k: [] for k in FIELDS} for _ in plans]
    idx = list(range(len(plans)))
    obs, info = env.reset(
        seed=seeds, options={"indices": idx, "poses": np.stack([first for first, _ in plans])}
    )
    for t in range(max(lengths)):
        for j, rec in enumerate(records):
            if t < lengths[j]:
                _record(rec, bundle, obs, info["pose"][j].copy(), j, cfg, gt=gt)
        if t + 1 < max(lengths):
            actions = np.zeros(env.num_envs, dtype=np.int64)  # idle envs stop (no move)
            actions[: len(plans)] = [acts[t] if t < len(acts) else 0 for _, acts in plans]
            obs, _, _, _, info = env.step(actions)
    return records


def _append_histories(out: dict[str, list], records: list[dict[str, list]], cfg) -> None:
    """Each window's history steps (``records``, driven from its path's first pose up to the
    window's) into ``out``'s history fields, padded to :func:`history_slots` steps."""
    n = history_slots(cfg)
    for rec in records:
        # the drive's last step is the window's first pose, recorded with the window itself
        length = len(rec["pose"]) - 1
        for k, (shape, dtype) in _step_fields(cfg).items():
            padded = np.zeros((n, *shape), dtype)
            if length:
                padded[:length] = np.stack(rec[k][:length])
            out[f"history_{k}"].append(padded)
        out["history_len"].append(np.int16(length))


def run(cfg: CollectConfig) -> Path:
    """Collect (or resume) the dataset; returns the HDF5 path.

    Each house is written to its own part file (``<output>.parts/<house>.h5``, written to a
    temporary name and renamed), and the parts are then appended, in the houses' order, to a
    copy of ``output`` (``.<name>.partial``) renamed over it: the data file is only ever
    replaced whole and copied once per run, not once per house, so a run killed at any moment
    leaves the last complete file and its finished parts, and the rerun resumes from there.
    With ``num_shards`` > 1 each job writes only its houses' parts (jobs may run side by side
    or on other machines sharing the folder); a run without ``shard`` then collects whatever
    is missing and merges."""
    if cfg.window < 1 or cfg.windows_per_house < 1:
        raise ConfigError("window and windows_per_house must be >= 1")
    if cfg.sampling not in ("goal_paths", "walk"):
        raise ConfigError(f"sampling={cfg.sampling!r}: use goal_paths or walk")
    if cfg.history and cfg.sampling != "goal_paths":
        raise ConfigError("history=true needs sampling=goal_paths (a walk's windows have no path)")
    if not 0 <= cfg.shard < cfg.num_shards:
        raise ConfigError(
            f"shard must lie in 0..num_shards-1, got shard={cfg.shard}, num_shards={cfg.num_shards}"
        )
    if cfg.sampling == "goal_paths" and not (
        1 <= cfg.min_path_steps <= cfg.max_path_steps and cfg.window <= cfg.max_path_steps + 1
    ):
        raise ConfigError(
            f"min_path_steps={cfg.min_path_steps}, max_path_steps={cfg.max_path_steps}, "
            f"window={cfg.window}: need 1 <= min_path_steps <= max_path_steps and "
            "window <= max_path_steps + 1"
        )
    houses = [Path(p) for p in cfg.scenes] or generate_houses(
        GenerateConfig(
            split=cfg.split,
            num_houses=cfg.num_houses,
            progress=False,
            house=HouseConfig(size=cfg.house_size),
        )
    )
    out = Path(cfg.output)
    # one run per output file, and per shard of it (shards write their own houses' parts)
    mine = out if cfg.num_shards == 1 else out.with_name(f"{out.name}.shard{cfg.shard}")
    with OutputLock(mine, "collect_map_data", beside=True):
        return _collect(cfg, houses, out)


def _collect(cfg: CollectConfig, houses: list[Path], out: Path) -> Path:
    parts = out.with_name(out.name + ".parts")
    parts.mkdir(parents=True, exist_ok=True)
    merged = _houses_done(out)
    mine = [(i, p) for i, p in enumerate(houses) if i % cfg.num_shards == cfg.shard]
    for i, path in tqdm(mine, desc="collect", unit="house", disable=not cfg.progress):
        part = parts / f"{path.name}.h5"
        if path.name in merged or part.exists():
            continue
        data = collect_house(path, cfg, np.random.default_rng([cfg.seed, i]))
        _append_house(part, cfg, data, {path.name})
    if cfg.num_shards > 1:
        return parts
    _merge(out, cfg, [p.name for p in houses if p.name not in merged], parts, merged)
    return out


def _copy_windows(src: h5py.Dataset, dst: h5py.Dataset, rows, at: int) -> None:
    """Copy windows ``rows`` of ``src`` to ``dst`` from row ``at`` on as compressed chunks (a
    chunk is one window; nothing is decompressed)."""
    zeros = (0,) * (src.ndim - 1)
    for j, i in enumerate(rows):
        mask, chunk = src.id.read_direct_chunk((int(i), *zeros))
        dst.id.write_direct_chunk((at + j, *zeros), chunk, mask)


def _merge(out: Path, cfg: CollectConfig, names: list[str], parts: Path, done: set[str]) -> None:
    """Append the part files of ``names`` (in that order) to a copy of ``out``, rename it over
    ``out``, then drop the parts. Streams one part at a time and copies the compressed chunks
    as they are (a chunk is one window; no decompression, so merging costs a file copy)."""
    if out.exists() and not names:
        shutil.rmtree(parts, ignore_errors=True)
        return
    tmp = _copy_to_partial(out)
    with h5py.File(tmp, "a") as f:
        _write_header(f, cfg)
        for name in names:
            with h5py.File(parts / f"{name}.h5", "r") as part:
                for k in ALL_FIELDS:
                    if k not in part or k not in f or not len(part[k]):
                        continue
                    n = f[k].shape[0]
                    f[k].resize(n + len(part[k]), axis=0)
                    _copy_windows(part[k], f[k], range(len(part[k])), n)
        f.attrs["scenes_done"] = json.dumps(sorted(done | set(names)))
    os.replace(tmp, out)
    shutil.rmtree(parts, ignore_errors=True)


def _houses_done(out: Path) -> set[str]:
    """The houses an existing file holds; ConfigError when it cannot be read (a file left by an
    interrupted run of an older mjnav, which wrote in place)."""
    if not out.exists():
        return set()
    try:
        with h5py.File(out, "r") as f:
            return set(json.loads(f.attrs.get("scenes_done", "[]")))
    except OSError as e:
        raise ConfigError(
            f"map data {out} is unreadable ({e}); it cannot be resumed — move it away (or "
            "delete it) and collect again"
        ) from None


def _write_header(f: h5py.File, cfg: CollectConfig) -> None:
    """The datasets (if new) and attributes of a map-data file."""
    agent = cfg.sim.agent
    _datasets(f, cfg)
    f.attrs.update(
        {
            "format": FORMAT,
            "K": agent.K,
            "crop_size": cfg.crop_size,
            "crop_cell_m": cfg.crop_cell_m,
            "num_classes": NUM_CATEGORIES,
            "window": cfg.window,
            "camera_height_m": agent.camera_height_m,
            "config": json.dumps(asdict(cfg), default=str),
        }
    )


def _copy_to_partial(out: Path) -> Path:
    """``.<name>.partial`` beside ``out``: a copy of ``out``, or none (removed) if it is new."""
    tmp = out.with_name(f".{out.name}.partial")
    if out.exists():
        shutil.copyfile(out, tmp)
    elif tmp.exists():
        tmp.unlink()
    return tmp


def _append_house(out: Path, cfg: CollectConfig, data: dict, done: set[str]) -> None:
    """``out`` with ``data`` appended, written to a copy and renamed over it."""
    tmp = _copy_to_partial(out)
    with h5py.File(tmp, "a") as f:
        _write_header(f, cfg)
        for name, rows in data.items():
            _append(f, name, rows)
        f.attrs["scenes_done"] = json.dumps(sorted(done))
    os.replace(tmp, out)


def subset(source: str | Path, output: str | Path, windows: int, seed: int = 0) -> Path:
    """A file of ``windows`` random windows of ``source`` (seeded, in file order), copied as
    compressed chunks; written to a temporary name and renamed. For training on a part of a
    large collection (the input cache is built per file)."""
    source, output = Path(source), Path(output)
    with h5py.File(source, "r") as src:
        n = src["depth"].shape[0]
        if not 1 <= windows <= n:
            raise ConfigError(f"windows={windows}: {source} holds {n}; choose 1..{n}")
        pick = np.sort(np.random.default_rng(seed).choice(n, windows, replace=False))
        tmp = output.with_name(f".{output.name}.partial")
        with h5py.File(tmp, "w") as dst:
            dst.attrs.update(dict(src.attrs))
            dst.attrs["subset_of"] = json.dumps(
                {"file": str(source), "windows": windows, "seed": seed}
            )
            for k in ALL_FIELDS:
                if k not in src:
                    continue
                d = src[k]
                out = dst.create_dataset(
                    k,
                    shape=(windows, *d.shape[1:]),
                    maxshape=(None, *d.shape[1:]),
                    dtype=d.dtype,
                    chunks=d.chunks,
                    compression=d.compression,
                    compression_opts=d.compression_opts,
                    shuffle=d.shuffle,
                )
                _copy_windows(d, out, pick, 0)
    os.replace(tmp, output)
    return output


def bytes_per_step(path: str | Path) -> float:
    """Disk use of the file per stored step."""
    with h5py.File(path, "r") as f:
        steps = f["depth"].shape[0] * f["depth"].shape[1]
    return os.path.getsize(path) / max(steps, 1)
