"""Map-prediction training data: agents driven through houses (along shortest paths to goals,
with exploratory turns, as L2M does), stored as windows of consecutive steps in HDF5.

File layout (the seam to ``mapping.dataset``; plain arrays, no learning here)::

    /depth      (N, T, H, W) float16   metres, 0 = invalid
    /semantic   (N, T, H, W) uint8     category ids of the segmentation
    /rgb        (N, T, H, W, 3) uint8  only with ``rgb=true`` (for a learned segmenter)
    /pose       (N, T, 3) float32      x, y, yaw in the house
    /gt_semantic  (N, T, S, S) uint8   ground-truth egocentric crop (0.1 m cells, agent at the
    /gt_occupancy (N, T, S, S) uint8   centre facing up): categories; unknown/occupied/free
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

from mjnav.categories import FREE_SPACE, NUM_CATEGORIES, VOID
from mjnav.errors import ConfigError
from mjnav.geometry import TURN_LEFT, TURN_RIGHT, toward_minimum
from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate_houses
from mjnav.scene.house import HouseConfig
from mjnav.scene.loader import SceneBundle, load_bundle
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv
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
    rgb: bool = False
    seed: int = 0
    progress: bool = True
    output: str = "outputs/map_data/train.h5"
    sim: SimConfig = field(default_factory=lambda: SimConfig(num_workers=0))


def semantic_crop(bundle: SceneBundle, pose: np.ndarray, size: int, cell_m: float) -> np.ndarray:
    """(S, S) categories of the bundle's semantic grid around ``pose``, agent at the centre
    facing up; void outside the grid."""
    spec, grid = bundle.sem_spec, bundle.semantic
    offs = (np.arange(size) + 0.5 - size / 2) * cell_m
    rows, cols = np.meshgrid(offs, offs, indexing="ij")
    fwd, left = -rows, -cols
    c, s = np.cos(pose[2]), np.sin(pose[2])
    x, y = pose[0] + c * fwd - s * left, pose[1] + s * fwd + c * left
    gc = np.floor((x - spec.origin[0]) / spec.cell_m).astype(int)
    gr = np.floor((y - spec.origin[1]) / spec.cell_m).astype(int)
    inside = (gr >= 0) & (gr < grid.shape[0]) & (gc >= 0) & (gc < grid.shape[1])
    out = np.full((size, size), VOID, dtype=np.uint8)
    out[inside] = grid[gr[inside], gc[inside]]
    return out


def occupancy_crop(semantic: np.ndarray) -> np.ndarray:
    """Spatial classes of a semantic crop: void → unknown (0), free-space → free (2), else 1."""
    out = np.ones(semantic.shape, dtype=np.uint8)
    out[semantic == FREE_SPACE] = 2
    out[semantic == VOID] = 0
    return out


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


def _datasets(f: h5py.File, cfg: CollectConfig, h: int, w: int) -> None:
    t, s = cfg.window, cfg.crop_size
    specs = {
        "depth": ((t, h, w), np.float16),
        "semantic": ((t, h, w), np.uint8),
        "pose": ((t, 3), np.float32),
        "gt_semantic": ((t, s, s), np.uint8),
        "gt_occupancy": ((t, s, s), np.uint8),
    }
    if cfg.rgb:
        specs["rgb"] = ((t, h, w, 3), np.uint8)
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


def collect_house(
    bundle_path: Path, cfg: CollectConfig, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """``windows_per_house`` windows of ``window`` steps in one house."""
    bundle = load_bundle(bundle_path)
    sim = SimConfig(
        **{**vars(cfg.sim), "modalities": ["depth", "semantic"] + (["rgb"] if cfg.rgb else [])}
    )
    env = MjNavVectorEnv([bundle_path], sim)
    follower = PathFollower(bundle, rng, cfg.explore_prob)
    out: dict[str, list] = {
        k: [] for k in ("depth", "semantic", "pose", "gt_semantic", "gt_occupancy", "rgb")
    }
    try:
        obs, info = env.reset(seed=int(rng.integers(1 << 31)))
        collided = False
        for _ in range(cfg.windows_per_house):
            window: dict[str, list] = {k: [] for k in out}
            for _ in range(cfg.window):
                pose = info["pose"][0].copy()
                sem = semantic_crop(bundle, pose, cfg.crop_size, cfg.crop_cell_m)
                window["depth"].append(obs["depth"][0].astype(np.float16))
                window["semantic"].append(obs["semantic"][0].copy())
                window["pose"].append(pose.astype(np.float32))
                window["gt_semantic"].append(sem)
                window["gt_occupancy"].append(occupancy_crop(sem))
                if cfg.rgb:
                    window["rgb"].append(obs["rgb"][0].copy())
                action = follower.act(pose, collided)
                obs, _, _, _, info = env.step(np.array([action]))
                collided = bool(info["collided"][0])
            for k, v in window.items():
                if v:
                    out[k].append(np.stack(v))
    finally:
        env.close()
    return {k: np.stack(v) for k, v in out.items() if v}


def run(cfg: CollectConfig) -> Path:
    """Collect (or resume) the dataset; returns the HDF5 path.

    The file on disk is only ever replaced whole: each house is appended to a copy
    (``.<name>.partial``) that is renamed over it, so a run killed at any moment leaves the
    last complete file (or none), and the rerun resumes from there."""
    if cfg.window < 1 or cfg.windows_per_house < 1:
        raise ConfigError("window and windows_per_house must be >= 1")
    houses = [Path(p) for p in cfg.scenes] or generate_houses(
        GenerateConfig(
            split=cfg.split,
            num_houses=cfg.num_houses,
            progress=False,
            house=HouseConfig(size=cfg.house_size),
        )
    )
    out = Path(cfg.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = _houses_done(out)
    for i, path in enumerate(tqdm(houses, desc="collect", unit="house", disable=not cfg.progress)):
        if path.name in done:
            continue
        data = collect_house(path, cfg, np.random.default_rng([cfg.seed, i]))
        done.add(path.name)
        _append_house(out, cfg, data, done)
    if not out.exists():  # nothing to collect (no houses): an empty, valid file
        _append_house(out, cfg, {}, done)
    return out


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


def _append_house(out: Path, cfg: CollectConfig, data: dict, done: set[str]) -> None:
    """``out`` with one more house, written to a copy and renamed over it."""
    tmp = out.with_name(f".{out.name}.partial")
    if out.exists():
        shutil.copyfile(out, tmp)
    elif tmp.exists():
        tmp.unlink()
    agent = cfg.sim.agent
    with h5py.File(tmp, "a") as f:
        _datasets(f, cfg, agent.height, agent.width)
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
        for name, rows in data.items():
            _append(f, name, rows)
        f.attrs["scenes_done"] = json.dumps(sorted(done))
    os.replace(tmp, out)


def bytes_per_step(path: str | Path) -> float:
    """Disk use of the file per stored step."""
    with h5py.File(path, "r") as f:
        steps = f["depth"].shape[0] * f["depth"].shape[1]
    return os.path.getsize(path) / max(steps, 1)
