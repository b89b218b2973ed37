"""Headless episode generation with the thesis's protocol (section 4.2.1).

Every combination of N of the given categories; a scene's episodes spread evenly over the
combinations it supports (all categories present and reachable); starts on the main free region,
at least ``min_start_distance_m`` (geodesic) outside every target's view points, so no episode is
solved at step 0. Per scene one file ``content/<scene>.json.gz`` (a finished scene is not redone
unless the settings, the format version or the scene changed since),
then the split's ``episodes.json.gz`` and ``summary.json`` with what was skipped and why.
"""

from __future__ import annotations

import gzip
import hashlib
import itertools
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mjnav.categories import TARGET_CATEGORIES, category_id
from mjnav.errors import ConfigError
from mjnav.scene.generate import GenerateConfig, bundle_name, split_dir
from mjnav.scene.generate import run as generate_houses
from mjnav.scene.house import HouseConfig
from mjnav.scene.loader import load_bundle
from mjnav.task.episode import EPISODE_FORMAT_VERSION, Episode, load_episodes, save_episodes
from mjnav.task.goals import SceneGoals

EPISODES_DIR = Path(__file__).resolve().parents[2] / "scenes" / "episodes"


@dataclass
class EpisodesConfig:
    """Schema of ``conf/generate_episodes.yaml``."""

    split: str = "val"
    num_targets: int = 2
    categories: list[str] = field(default_factory=lambda: list(TARGET_CATEGORIES))
    num_scenes: int = 10
    episodes_per_scene: int = 68
    min_start_distance_m: float = 1.0
    seed: int = 0
    scenes_dir: str = ""  # bundles; empty: the split's folder for house_size (generated if missing)
    house_size: str = "large"  # the houses' size preset (mjnav.scene.house.SIZE_PRESETS)
    output: str = ""  # empty: scenes/episodes/<split>_n<N>
    shard: int = 0
    num_shards: int = 1
    max_tries: int = 200  # start samples per episode before the combination is given up
    progress: bool = True

    def validate(self) -> None:
        for c in self.categories:
            category_id(c)  # names the valid ones
        if len(set(self.categories)) != len(self.categories):
            raise ConfigError(f"categories repeat: {self.categories}")
        if not 1 <= self.num_targets <= len(self.categories):
            raise ConfigError(
                f"num_targets={self.num_targets} must lie in 1..{len(self.categories)} (the categories given)"
            )
        if self.episodes_per_scene < 1 or self.num_scenes < 1:
            raise ConfigError("num_scenes and episodes_per_scene must be >= 1")

    def scenes_folder(self) -> Path:
        return split_dir(self.split, self.scenes_dir, self.house_size)

    def settings(self) -> dict:
        """Every field that decides which episodes are made (not where or how they are run)."""
        skip = {"output", "shard", "num_shards", "progress"}
        return {k: v for k, v in asdict(self).items() if k not in skip} | {
            "format_version": EPISODE_FORMAT_VERSION
        }

    def output_dir(self) -> Path:
        """``output``, or a folder of its own for these settings (content-addressed), so runs
        with other settings never share — or overwrite — one."""
        if self.output:
            return Path(self.output)
        digest = hashlib.sha256(json.dumps(self.settings(), sort_keys=True).encode()).hexdigest()
        return EPISODES_DIR / f"{self.split}_n{self.num_targets}_{digest[:10]}"

    def merged_path(self) -> Path:
        """The merged episodes file of these settings (what :func:`run` returns)."""
        return self.output_dir() / "episodes.json.gz"


def scene_episodes(
    goals: SceneGoals, cfg: EpisodesConfig, rng: np.random.Generator
) -> tuple[list[Episode], dict]:
    """The episodes of one scene and a summary of its combinations (made, skipped and why)."""
    bundle, scene = goals.bundle, goals.bundle.path.name
    combos = list(itertools.combinations(cfg.categories, cfg.num_targets))
    supported = [c for c in combos if all(x in goals.categories for x in c)]
    summary = {
        "combinations": len(combos),
        "missing": ["+".join(c) for c in combos if c not in supported],
        "unreachable_start": [],
    }
    if not supported:
        return [], summary
    counts = np.full(len(supported), cfg.episodes_per_scene // len(supported))
    counts[: cfg.episodes_per_scene % len(supported)] += 1
    cells = np.flatnonzero(goals.main_component)
    episodes = []
    for combo, count in zip(supported, counts, strict=True):
        fields = {c: goals.category_field(c) for c in combo}
        far = np.all(
            [
                np.isfinite(f.flat[cells]) & (f.flat[cells] >= cfg.min_start_distance_m)
                for f in fields.values()
            ],
            axis=0,
        )
        candidates = cells[far]
        if len(candidates) == 0:
            summary["unreachable_start"].append("+".join(combo))
            continue
        for _ in range(int(count)):
            start = int(candidates[rng.integers(len(candidates))])
            route = goals.route(start, list(combo), with_path=True)
            if not np.isfinite(route.length_m):
                continue
            episodes.append(_episode(bundle, scene, len(episodes), start, combo, goals, rng, route))
    summary["episodes"] = len(episodes)
    return episodes, summary


def path_waypoints(spec, path_cells: list[int], keep: list[int]) -> list[list[float]]:
    """World [x, y] (m) of a route's cells where it turns, its ends and the ``keep`` cells:
    the polyline through them is the route itself (collinear cells dropped)."""
    rc = np.array(np.unravel_index(np.asarray(path_cells, dtype=np.int64), spec.shape)).T
    step = np.diff(rc, axis=0)
    turn = np.r_[True, np.any(step[1:] != step[:-1], axis=1), True] if len(rc) > 1 else [True]
    turn = np.asarray(turn) | np.isin(np.asarray(path_cells), keep)
    xy = spec.to_world(rc[turn])
    return [[round(float(x), 4), round(float(y), 4)] for x, y in xy]


def _episode(bundle, scene, k, start, combo, goals, rng, route) -> Episode:
    spec = bundle.nav_spec
    x, y = spec.to_world(np.array(np.unravel_index(start, spec.shape)))
    yaw = float(rng.uniform(-np.pi, np.pi))
    instances = [
        goals.instance_at(c, cell) for c, cell in zip(route.order, route.reach_cells, strict=True)
    ]
    goal_list = {
        c: [
            {"object_id": i.object_id, "position": [round(v, 4) for v in i.position]}
            for i in goals.instances[c]
        ]
        for c in combo
    }
    return Episode(
        episode_id=f"{scene}:{k:04d}",
        scene_id=scene,
        start_position=[round(float(x), 4), round(float(y), 4), 0.0],
        start_rotation=[float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))],
        object_categories=list(combo),
        goals=goal_list,
        info={
            "geodesic_distance": round(route.length_m, 4),
            "best_order": route.order,
            "best_instances": instances,
            "shortest_path": path_waypoints(spec, route.path_cells, route.reach_cells),
            "start_yaw": yaw,
        },
    )


def run(cfg: EpisodesConfig) -> Path:
    """Generate (or resume) the split's episodes; returns the merged episodes file."""
    cfg.validate()
    out = cfg.output_dir()
    (out / "content").mkdir(parents=True, exist_ok=True)
    houses = GenerateConfig(
        split=cfg.split,
        num_houses=cfg.num_scenes,
        output=cfg.scenes_dir,
        progress=False,
        house=HouseConfig(size=cfg.house_size),
    )
    folder = cfg.scenes_folder()
    names = scene_names(cfg)
    if not all((folder / n / "manifest.json").exists() for n in names):
        generate_houses(houses)
    mine = [(i, n) for i, n in enumerate(names) if i % cfg.num_shards == cfg.shard]
    for i, name in tqdm(mine, desc=f"episodes {cfg.split}", unit="scene", disable=not cfg.progress):
        path = out / "content" / f"{name}.json.gz"
        key = content_key(cfg, folder / name)
        if _cached_key(path) == key:
            continue
        goals = SceneGoals.from_bundle(load_bundle(folder / name))
        episodes, summary = scene_episodes(goals, cfg, np.random.default_rng([cfg.seed, i]))
        save_episodes(episodes, path, {"summary": summary, "key": key})
    return merge(cfg, names)


def scene_names(cfg: EpisodesConfig) -> list[str]:
    """The houses the episodes are made on. A ``scenes_dir`` holding bundles that are not the
    split's generated houses (imported or converted ones, named as their sources) gives every
    bundle in it, by name; otherwise the split's first ``num_scenes`` houses (generated where
    missing)."""
    folder = cfg.scenes_folder()
    if cfg.scenes_dir and folder.is_dir():
        generated = re.compile(rf"{re.escape(cfg.split)}_\d+")
        bundles = sorted(p.parent.name for p in folder.glob("*/manifest.json"))
        if any(not generated.fullmatch(b) for b in bundles):
            return bundles
    return [bundle_name(cfg.split, i) for i in range(cfg.num_scenes)]


def content_key(cfg: EpisodesConfig, bundle_dir: Path) -> dict:
    """What a scene's episodes depend on — every setting and the scene's own hash: a cached
    file with another key is made again."""
    settings = {k: v for k, v in cfg.settings().items() if k not in ("num_scenes", "scenes_dir")}
    manifest = hashlib.sha256((bundle_dir / "manifest.json").read_bytes()).hexdigest()
    return settings | {"manifest_sha256": manifest}


def _cached_key(path: Path) -> dict | None:
    """The key a finished scene file was made with (None: absent, unreadable, or older)."""
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            return json.load(f).get("key")
    except (OSError, EOFError, json.JSONDecodeError):
        return None


def merge(cfg: EpisodesConfig, names: list[str]) -> Path:
    """Merge the finished scenes into ``episodes.json.gz`` and write ``summary.json``."""
    out = cfg.output_dir()
    episodes, summaries, manifests = [], {}, {}
    for name in names:
        path = out / "content" / f"{name}.json.gz"
        key = content_key(cfg, cfg.scenes_folder() / name)
        if _cached_key(path) == key:
            episodes += load_episodes(path)
            with gzip.open(path, "rt") as f:
                summaries[name] = json.load(f)["summary"]
            manifests[name] = key["manifest_sha256"]
    used = {c for e in episodes for c in e.object_categories}
    absent = [c for c in cfg.categories if c not in used and len(summaries) == len(names)]
    summary = {
        "split": cfg.split,
        "num_targets": cfg.num_targets,
        "categories": cfg.categories,
        "scenes": summaries,
        "episodes": len(episodes),
        "scenes_done": len(summaries),
        "scenes_total": len(names),
        "categories_absent": absent,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    if absent:
        raise ConfigError(
            f"no scene of split {cfg.split} has a reachable {', '.join(absent)}; drop it from categories"
        )
    merged, header = cfg.merged_path(), {"config": cfg.settings(), "scenes": sorted(summaries)}
    if _merged_header(merged) == header:
        return merged  # the same episodes: not rewritten (an evaluation only reads it)
    return save_episodes(episodes, merged, header)


def _merged_header(path: Path) -> dict | None:
    try:
        with gzip.open(path, "rt", encoding="utf-8") as f:
            data = json.load(f)
        return {"config": data.get("config"), "scenes": data.get("scenes")}
    except (OSError, EOFError, json.JSONDecodeError):
        return None
