"""Multi-object navigation evaluation (the project's main job): the agent — L2M ensemble +
eq. 3.3 goals + planner, or a baseline — on an episodes file, batched envs, resumable.

    python tools/evaluate.py                                  # shipped ensemble, default episodes
    python tools/evaluate.py method=frontier output=outputs/eval/frontier
    python tools/evaluate.py method=oracle per_combination=0 num_episodes=0   # every episode
    python tools/evaluate.py checkpoints=outputs/mapper/baseline segmentation=gt
    python tools/evaluate.py -m shard=0,1,2,3 num_shards=4    # shards in parallel (joblib)

Writes into ``output``: results.jsonl (one record per episode and stop mode; finished ones are
kept when a run is resumed), summary.json, table.md (thesis 4.2.3: Success, Progress, SPL, PPL
with 95 % intervals for oracle_stop false and true), success/progress_per_combination.png
(figures 4.5, 4.6), timing.json and, for ``videos`` episodes, a top-down MP4 (predicted
semantics with the path and goals | uncertainty | ground truth).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig
from tqdm import tqdm

from mapping.online import OnlineMapper
from mapping.projection import ProjectionConfig
from mapping.train import segmenter_for
from mjnav.categories import CATEGORY_ID, FREE_SPACE, NUM_CATEGORIES
from mjnav.cli import run_tool
from mjnav.errors import ConfigError
from mjnav.scene.generate import split_dir
from mjnav.scene.loader import load_bundle
from mjnav.scene.preview import category_palette
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv
from mjnav.task.episode import Episode, load_episodes
from mjnav.task.generate import EpisodesConfig
from mjnav.task.generate import run as generate_episodes
from mjnav.task.goals import SceneGoals
from mjnav.task.report import combination_plots, read_results, summary, table
from mjnav.task.tracker import EpisodeTracker, TaskConfig
from policy.agent import AgentConfig, GridFrame
from policy.evaluation import METHODS, LoopConfig, Slot, Timing, load_ensemble_checked, run_slots


@dataclass
class EvaluateConfig:
    """Schema of ``conf/evaluate.yaml``."""

    method: str = "l2m"  # l2m: the ensemble's maps; frontier: projection only; oracle: true map
    checkpoints: str = "weights/l2m_best"  # a folder of member*.pt (method=l2m)
    model: dict = field(default_factory=dict)  # expected model config fields (e.g. lstm: true)
    segmentation: str = "learned"  # learned (the segmenter on RGB) or gt (simulator labels)
    segmenter: str = "weights/segmenter.pt"
    episodes: str = ""  # an episodes file; empty: generate ``generate`` (cached)
    generate: EpisodesConfig = field(default_factory=lambda: EpisodesConfig(split="val"))
    scenes_dir: str = ""  # where the episodes' scenes are; empty: scenes/<split>
    per_combination: int = 1  # episodes per target combination (0: all)
    num_episodes: int = 4  # at most this many (0: no limit); 4 keeps the main job under 15 min
    episode_ids: list[str] = field(default_factory=list)  # only these (e.g. to look at failures)
    oracle_stop: list[bool] = field(default_factory=lambda: [False, True])
    batch: int = 8  # envs stepped together (episodes of one house)
    shard: int = 0
    num_shards: int = 1
    videos: int = 1  # top-down videos of the first episodes
    report_only: bool = False  # run nothing: merge output/ and output/shard*/ results, report
    output: str = "outputs/eval/l2m"
    threads: int = 0  # torch threads (0: torch's default)
    progress: bool = True
    sim: SimConfig = field(default_factory=lambda: SimConfig(num_workers=0))
    task: TaskConfig = field(default_factory=TaskConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)


ConfigStore.instance().store(name="evaluate_schema", node=EvaluateConfig)


def select_episodes(episodes: list[Episode], per_combination: int, limit: int) -> list[Episode]:
    """``per_combination`` episodes of each target combination, the scenes taken in turn and
    the starting scene moved on by one from one combination to the next (so a small set still
    spans the houses, and a larger ``per_combination`` extends a smaller one's selection: a run
    resumed with more episodes keeps what it has); then at most ``limit``."""
    if per_combination > 0:
        by_combo: dict[str, dict[str, list[Episode]]] = defaultdict(lambda: defaultdict(list))
        for e in episodes:
            by_combo["+".join(sorted(e.object_categories))][e.scene_id].append(e)
        chosen, turn = [], 0
        for combo in sorted(by_combo):
            lists = [by_combo[combo][s] for s in sorted(by_combo[combo])]
            picked, depth = [], 0
            while len(picked) < per_combination and depth < max(map(len, lists)):
                for j in range(len(lists)):
                    s = lists[(turn + j) % len(lists)]
                    if depth < len(s) and len(picked) < per_combination:
                        picked.append(s[depth])
                depth += 1
            turn += 1  # so a larger per_combination extends a smaller one's selection
            chosen += picked
        episodes = chosen
    return episodes[:limit] if limit > 0 else episodes


def _episodes(cfg: EvaluateConfig) -> tuple[list[Episode], Path]:
    path = Path(cfg.episodes) if cfg.episodes else generate_episodes(cfg.generate)
    eps = load_episodes(path)
    if cfg.episode_ids:
        eps = [e for e in eps if e.episode_id in set(cfg.episode_ids)]
    else:
        eps = select_episodes(eps, cfg.per_combination, cfg.num_episodes)
    scenes = Path(cfg.scenes_dir) if cfg.scenes_dir else cfg.generate.scenes_folder()
    if cfg.episodes and not cfg.scenes_dir and eps:
        scenes = split_dir(eps[0].scene_id.rsplit("_", 1)[0], "", cfg.generate.house_size)
    missing = sorted(
        {e.scene_id for e in eps if not (scenes / e.scene_id / "manifest.json").exists()}
    )
    if missing:
        raise ConfigError(
            f"{path}: scenes {', '.join(missing[:5])} are not in {scenes}; generate them "
            "(tools/generate_houses.py) or set scenes_dir"
        )
    return eps, scenes


class Recorder:
    """Top-down frames of recorded episodes: predicted semantics (path, goals) | σ | truth."""

    def __init__(self, out: Path, palette: np.ndarray, scale: int = 3):
        self.out, self.palette, self.scale = out, palette, scale
        self.frames: dict[str, list[np.ndarray]] = defaultdict(list)
        self.paths: dict[str, list[np.ndarray]] = defaultdict(list)

    def __call__(self, i, slot: Slot, agent, view) -> None:
        import cv2

        key = f"{slot.tracker.episode.episode_id}_{'oracle' if slot.tracker.cfg.oracle_stop else 'own'}stop"
        frame = slot.frame
        self.paths[key].append(view["pose"][:2])
        pred = self.palette[view["mu"].argmax(0)]
        targets = slot.targets
        sig = view["sigma"][targets].max(0) if targets else np.zeros(frame.shape)
        sig = cv2.applyColorMap(
            (255 * np.clip(sig / max(sig.max(), 1e-6), 0, 1)).astype(np.uint8), cv2.COLORMAP_VIRIDIS
        )[..., ::-1]
        truth = self.palette[slot.oracle_mu.argmax(0)] if slot.oracle_mu is not None else pred
        panels = []
        for img in (pred, sig, truth):
            img = np.ascontiguousarray(
                cv2.resize(
                    img[::-1], None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_NEAREST
                )
            )
            h = img.shape[0]

            def px(xy, h=h):
                rc = (np.asarray(xy) - frame.origin) / frame.cell_m
                return int(rc[0] * self.scale), int(h - rc[1] * self.scale)

            pts = np.array([px(p) for p in self.paths[key]], np.int32).reshape(-1, 1, 2)
            cv2.polylines(img, [pts], False, (255, 255, 255), 1)
            for c in agent.path:
                cv2.circle(img, px(frame.world(c.cell)), 5, (255, 0, 0), 2)
            cv2.circle(img, px(view["pose"][:2]), 4, (255, 255, 0), -1)
            panels.append(img)
        self.frames[key].append(np.concatenate(panels, 1))

    def write(self) -> list[Path]:
        import cv2

        paths = []
        for key, frames in self.frames.items():
            path = self.out / f"video_{key}.mp4"
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.mp4")
            h, w = frames[0].shape[:2]
            vw = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), 10, (w, h))
            for f in frames:
                vw.write(np.ascontiguousarray(f[..., ::-1]))
            vw.release()
            os.replace(tmp, path)
            cv2.imwrite(str(path.with_suffix(".png")), frames[-1][..., ::-1])
            paths.append(path)
        self.frames.clear()
        return paths


def _slots(eps_modes, bundle, goals, frame, cfg, record_keys) -> list[Slot]:
    sem = bundle.semantic
    oracle_mu = np.zeros((NUM_CATEGORIES, *sem.shape), np.float32)
    oracle_mu[sem, np.arange(sem.shape[0])[:, None], np.arange(sem.shape[1])[None]] = 1.0
    nav = bundle.nav_spec
    nav_frame = GridFrame(np.asarray(nav.origin, float), nav.cell_m, bundle.navigation.shape)
    out = []
    for ep, stop in eps_modes:
        targets = [CATEGORY_ID[c] for c in ep.object_categories]
        task = TaskConfig(**{**asdict(cfg.task), "oracle_stop": stop})
        out.append(
            Slot(
                tracker=EpisodeTracker(ep, goals, task),
                targets=targets,
                names={CATEGORY_ID[c]: c for c in ep.object_categories},
                start_pose=np.array([*ep.start_position[:2], ep.start_yaw]),
                frame=frame,
                own_stop=not stop,
                oracle_mu=oracle_mu,
                oracle_free=bundle.navigation,  # the true free space, inflated, 0.05 m
                oracle_free_frame=nav_frame,
                oracle_free_inflated=True,
                oracle_map_free=sem == FREE_SPACE,
                record=(ep.episode_id, stop) in record_keys,
            )
        )
    return out


def report(out: Path, method: str, results: list[dict], timing: dict | None = None) -> None:
    """summary.json, table.md and the per-combination plots of ``results`` into ``out``."""
    summ = summary(results)
    (out / "summary.json").write_text(json.dumps(summ, indent=1))
    (out / "table.md").write_text(table({method: summ}) + "\n")
    combination_plots(results, out, title=method)
    if timing:
        (out / "timing.json").write_text(json.dumps(timing, indent=1))


def _fresh_results(path: Path, episodes: list[Episode]) -> list[dict]:
    """The records of ``path``, without those made on another version of one of ``episodes``
    (their shortest route differs: an older episode file or format); the file is rewritten
    without them, so they are run again."""
    d = {e.episode_id: float(e.info["geodesic_distance"]) for e in episodes}
    records = read_results(path)
    fresh = [
        r
        for r in records
        if r["episode_id"] not in d or abs(r["geodesic_distance_m"] - d[r["episode_id"]]) < 1e-6
    ]
    if len(fresh) < len(records):
        print(
            f"{path}: {len(records) - len(fresh)} results were made on other versions of these "
            "episodes (another shortest route); running them again"
        )
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text("".join(json.dumps(r) + "\n" for r in fresh))
        tmp.replace(path)
    return fresh


def merge_shards(cfg: EvaluateConfig) -> Path:
    """The report over every shard's results (``num_shards`` runs of one ``output``)."""
    out = Path(cfg.output)
    results = read_results(out / "results.jsonl")
    for shard in sorted(out.glob("shard*/results.jsonl")):
        results += read_results(shard)
    if not results:
        raise ConfigError(f"no results.jsonl in {out} or {out}/shard*/; run the evaluation first")
    report(out, cfg.method, results)
    return out


def run(cfg: EvaluateConfig) -> Path:
    if cfg.report_only:
        return merge_shards(cfg)
    if cfg.method not in METHODS:
        raise ConfigError(f"method={cfg.method!r}: use one of {', '.join(METHODS)}")
    cfg.agent.goals.validate()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    out = Path(cfg.output)
    if cfg.num_shards > 1:
        out = out / f"shard{cfg.shard}"
    out.mkdir(parents=True, exist_ok=True)
    eps, scenes = _episodes(cfg)
    eps = [e for k, e in enumerate(eps) if k % cfg.num_shards == cfg.shard]
    results_path = out / "results.jsonl"
    done = {(r["episode_id"], r["oracle_stop"]) for r in _fresh_results(results_path, eps)}
    todo = [(e, s) for e in eps for s in cfg.oracle_stop if (e.episode_id, s) not in done]
    record = {(e.episode_id, s) for e in eps[: cfg.videos] for s in cfg.oracle_stop}
    sim = SimConfig(
        **{
            **vars(cfg.sim),
            "modalities": ["depth", "semantic"]
            + (["rgb"] if cfg.segmentation == "learned" else []),
        }
    )
    mapper_parts = None
    if cfg.method != "oracle":
        ensemble = (
            load_ensemble_checked(cfg.checkpoints, cfg.model) if cfg.method == "l2m" else None
        )
        segmenter = segmenter_for(cfg.segmentation, cfg.segmenter)
        if segmenter is not None:
            segmenter.for_inference()  # BatchNorm folded, channels-last (same labels, faster)
        proj = ProjectionConfig(camera_height_m=sim.agent.camera_height_m)
        mapper_parts = (ensemble, segmenter, proj)
    (out / "config.json").write_text(json.dumps(asdict(cfg), indent=1, default=str))
    for stale in out.glob(".video_*.tmp.mp4"):  # of a run killed while writing a video
        stale.unlink(missing_ok=True)
    recorder = Recorder(out, category_palette())
    timing = Timing()
    by_scene: dict[str, list] = defaultdict(list)
    for e, s in todo:
        by_scene[e.scene_id].append((e, s))
    bar = tqdm(
        total=len(todo), desc=f"evaluate {cfg.method}", unit="episode", disable=not cfg.progress
    )
    t_start = time.perf_counter()
    for scene, items in by_scene.items():
        bundle = load_bundle(scenes / scene)
        goals = SceneGoals.from_bundle(bundle)
        spec = bundle.sem_spec
        frame = GridFrame(np.asarray(spec.origin, float), spec.cell_m, bundle.semantic.shape)
        for a in range(0, len(items), cfg.batch):
            chunk = items[a : a + cfg.batch]
            slots = _slots(chunk, bundle, goals, frame, cfg, record)
            mapper = None
            if mapper_parts is not None:
                ens, seg, proj = mapper_parts
                mapper = OnlineMapper(len(slots), sim.agent.K, proj, ens, segmenter=seg)
            env = MjNavVectorEnv([scenes / scene] * len(slots), sim)
            try:
                results = run_slots(
                    env,
                    slots,
                    cfg.agent,
                    mapper,
                    cfg.method,
                    cfg.loop,
                    on_step=recorder,
                    progress=bar.update,
                    timing=timing,
                )
            finally:
                env.close()
            recorder.write()  # before the results: a recorded result always has its video
            with open(results_path, "a") as f:
                for r in results:
                    f.write(json.dumps({**r, "method": cfg.method}) + "\n")
    bar.close()
    wall = time.perf_counter() - t_start
    timing_json = None
    if timing.env_steps:
        timing_json = {
            "wall_s": wall,
            "env_steps": timing.env_steps,
            "env_steps_per_s": timing.env_steps / wall,
            "share": {k: getattr(timing, k) / wall for k in ("sim", "mapping", "planning")},
        }
    report(out, cfg.method, read_results(results_path), timing_json)
    return out


@hydra.main(version_base="1.3", config_path="../conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    t0 = time.perf_counter()
    out = run_tool(run, cfg)
    print((out / "table.md").read_text())
    print(f"done in {time.perf_counter() - t0:.0f} s; results, plots and videos in {out.resolve()}")


if __name__ == "__main__":
    sys.exit(main())
