"""Multi-object navigation evaluation (the project's main job): the agent — L2M ensemble +
eq. 3.3 goals + planner, or a baseline — on an episodes file, batched envs, resumable.

    python tools/evaluate.py                                  # shipped ensemble, default episodes
    python tools/evaluate.py method=frontier output=outputs/eval/frontier
    python tools/evaluate.py method=oracle per_combination=0 num_episodes=0   # every episode
    python tools/evaluate.py checkpoints=outputs/mapper/baseline segmentation=gt
    python tools/evaluate.py -m shard=0,1,2,3 num_shards=4    # shards in parallel (joblib)
    python tools/evaluate.py workers=1 loop.in_flight=32      # one process, 32 episodes at once

Writes into ``output``: results.jsonl (one record per episode and stop mode; finished ones are
kept when a run is resumed), summary.json, table.md (thesis 4.2.3: Success, Progress, SPL, PPL
with 95 % intervals for oracle_stop false and true), success/progress_per_combination.png
(figures 4.5, 4.6), timing.json and, for ``videos`` episodes, a top-down MP4 (predicted
semantics with the path and goals | uncertainty | ground truth).

The loop, the map sources, episode selection, resuming and recording are the library's
(:mod:`policy.engine`, :mod:`policy.maps`, :mod:`policy.protocol`); this file wires mjnav's
simulator, scene bundles and episode trackers to them. ``workers`` processes (default: one per
core) each run whole houses with torch on one thread — a second CPU-bound job on the machine then
slows the run in proportion to the cores it takes, instead of stalling torch's spinning threads.
"""

from __future__ import annotations

import functools
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig
from tqdm import tqdm

from mapping.evaluate import load_ensemble
from mapping.models import inference_precision
from mapping.projection import ProjectionConfig
from mapping.train import segmenter_for
from mjnav.children import die_with_parent
from mjnav.cli import LogProgress, run_tool
from mjnav.errors import ConfigError
from mjnav.files import OutputLock
from mjnav.scene.generate import split_dir
from mjnav.scene.loader import load_bundle
from mjnav.scene.preview import category_palette
from mjnav.sim.envs import SimConfig
from mjnav.sim.vector import MjNavVectorEnv
from mjnav.task.episode import Episode, load_episodes
from mjnav.task.generate import EpisodesConfig
from mjnav.task.generate import run as generate_episodes
from mjnav.task.goals import SceneGoals
from mjnav.task.report import combination_plots, summary, table
from mjnav.task.tracker import EpisodeTracker, TaskConfig
from policy.agent import AgentConfig
from policy.engine import Engine, Job, LoopConfig, Timing
from policy.maps import (
    PREDICTION_POINTS,
    SOURCES,
    HouseTruth,
    L2MMaps,
    MapSource,
    PerfectMaps,
    ProjectionMaps,
    TrueMaps,
)
from policy.protocol import (
    Recorder,
    ResultsLog,
    SittingLog,
    new_sitting,
    run_workers,
    select_episodes,
    sitting_times,
    split_by_house,
    unique_results,
)
from policy.stop_calibration import stop_for


@dataclass
class EvaluateConfig:
    """Schema of ``conf/evaluate.yaml``."""

    # l2m: the ensemble's maps; l2m_perfect: L2M with the ground truth's crop in the ensemble's
    # place (its ceiling); frontier: projection only; oracle: the true map
    method: str = "l2m"
    # a folder of member*.pt (method=l2m): the baseline ensemble on L2M's data protocol, the
    # best measured for navigation (weights/README.md; the thesis's best: weights/l2m_best_paths)
    checkpoints: str = "weights/l2m_baseline_paths"
    model: dict = field(default_factory=dict)  # expected model config fields (e.g. lstm: true)
    segmentation: str = "learned"  # learned (the segmenter on RGB) or gt (simulator labels)
    segmenter: str = "weights/segmenter_paths.pt"
    # the own stop's thresholds that agent.stop leaves unset come from this calibration; empty:
    # the one stored beside the segmenter (<segmenter>.stop.json; weights/gt_labels.stop.json for
    # segmentation=gt), written by tools/calibrate_stop.py write=true
    stop_calibration: str = ""
    predict_every: int = 1  # the ensemble predicts every k steps (1: every step, the thesis)
    precision: str = "fp32"  # the networks' inference: fp32, or bf16 (≈ 2× faster with AMX)
    # l2m: where the agent observed labelled points, μ is revised by them, the prediction
    # weighted as this many points; null: μ is the fused prediction alone (the thesis)
    prediction_points: float | None = PREDICTION_POINTS
    episodes: str = ""  # an episodes file; empty: generate ``generate`` (cached)
    generate: EpisodesConfig = field(default_factory=lambda: EpisodesConfig(split="val"))
    scenes_dir: str = ""  # where the episodes' scenes are; empty: scenes/<split>
    # episodes per target combination (0: all); 2 (the main job): 20 episodes over the 10 houses
    per_combination: int = 2
    num_episodes: int = 0  # at most this many (0: no limit)
    episode_ids: list[str] = field(default_factory=list)  # only these (e.g. to look at failures)
    oracle_stop: list[bool] = field(default_factory=lambda: [False, True])
    shard: int = 0
    num_shards: int = 1
    workers: int = 0  # processes, whole houses each (0: one per core, at most one per house)
    videos: int = 1  # top-down videos of the first episodes
    report_only: bool = False  # run nothing: merge output/ and output/shard*/ results, report
    output: str = "outputs/eval/l2m"
    threads: int = 0  # torch threads per process (0: 1 with several workers, else torch's)
    progress: bool = True
    sim: SimConfig = field(default_factory=lambda: SimConfig(num_workers=0))
    task: TaskConfig = field(default_factory=TaskConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)


ConfigStore.instance().store(name="evaluate_schema", node=EvaluateConfig)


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


def house_jobs(scene_dir: Path, items: list[tuple[Episode, bool]], task: TaskConfig, record: set):
    """The engine's jobs for (episode, oracle_stop) pairs of one house."""
    bundle = load_bundle(scene_dir)
    goals, truth = SceneGoals.from_bundle(bundle), HouseTruth.from_bundle(bundle)
    return [
        Job.from_episode(
            ep,
            stop,
            str(scene_dir),
            EpisodeTracker(ep, goals, replace(task, oracle_stop=stop)),
            truth,
            record=(ep.episode_id, stop) in record,
        )
        for ep, stop in items
    ]


def map_source(cfg: EvaluateConfig, camera_height_m: float) -> MapSource:
    """The method's map source, its models loaded."""
    if cfg.method == "oracle":
        return TrueMaps()
    segmenter = segmenter_for(cfg.segmentation, cfg.segmenter)
    if segmenter is not None:
        segmenter.for_inference()  # BatchNorm folded, channels-last (same labels, faster)
    proj = ProjectionConfig(camera_height_m=camera_height_m)
    kw = {"predict_every": cfg.predict_every, "precision": cfg.precision}
    if cfg.method == "frontier":
        return ProjectionMaps(proj, segmenter, **kw)
    if cfg.method == "l2m_perfect":
        return PerfectMaps(proj, segmenter, prediction_points=cfg.prediction_points, **kw)
    return L2MMaps(
        load_ensemble(cfg.checkpoints, cfg.model),
        proj,
        segmenter,
        prediction_points=cfg.prediction_points,
        **kw,
    )


def own_stop_thresholds_used(cfg: EvaluateConfig) -> bool:
    """Whether the run's agents decide their own stops on observed evidence (the thresholds of
    ``agent.stop`` matter): a learned or projected map, own-stop runs, the evidence rule."""
    return cfg.method != "oracle" and False in cfg.oracle_stop and cfg.agent.stop.rule == "evidence"


def _sim(cfg: EvaluateConfig) -> SimConfig:
    extra = ["rgb"] if cfg.segmentation == "learned" and cfg.method != "oracle" else []
    return SimConfig(**{**vars(cfg.sim), "modalities": ["depth", "semantic", *extra]})


def report(out: Path, method: str, results: list[dict], timing: dict | None = None) -> None:
    """summary.json, table.md and the per-combination plots of ``results`` into ``out``."""
    summ = summary(results)
    (out / "summary.json").write_text(json.dumps(summ, indent=1))
    (out / "table.md").write_text(table({method: summ}) + "\n")
    combination_plots(results, out, title=method)
    if timing:
        (out / "timing.json").write_text(json.dumps(timing, indent=1))


def merge_shards(cfg: EvaluateConfig) -> Path:
    """The report over every shard's results (``num_shards`` runs of one ``output``)."""
    out = Path(cfg.output)
    results = ResultsLog(out).records()
    for shard in sorted(out.glob("shard*")):
        results += ResultsLog(shard).records()
    unique_results(results, f"{out} and its shard*/ folders")
    if not results:
        raise ConfigError(f"no results.jsonl in {out} or {out}/shard*/; run the evaluation first")
    report(out, cfg.method, results)
    return out


def run_part(
    cfg: EvaluateConfig,
    out: Path,
    scenes: Path,
    todo: list,
    record: set,
    part: int | None,
    parent: int | None = None,
    progress: bool = True,
    sitting: str = "",
) -> dict:
    """One process's share: the (episode, oracle_stop) pairs ``todo``, whole houses; results
    appended to ``out``'s results log (its part file for ``part``), its progress to the
    sittings log (``sitting``: this run's id). Returns its timing."""
    sittings = SittingLog(out, sitting or new_sitting(), part)
    if parent is not None:
        die_with_parent(parent)
        os.environ["LP_NUM_THREADS"] = "0"  # llvmpipe rasterises in this process's thread
    threads = cfg.threads or (1 if part is not None else 0)
    if threads:
        torch.set_num_threads(threads)
    sim = _sim(cfg)
    source = map_source(cfg, sim.agent.camera_height_m)
    jobs = []
    for scene in dict.fromkeys(e.scene_id for e, _ in todo):
        jobs += house_jobs(
            scenes / scene, [(e, s) for e, s in todo if e.scene_id == scene], cfg.task, record
        )
    log, recorder = ResultsLog(out, part), Recorder(out, category_palette())
    desc = f"evaluate {cfg.method}" + ("" if part is None else f" [{part}]")
    bar = tqdm(
        total=len(jobs),
        desc=desc,
        unit="episode",
        disable=not progress,
        position=part or 0,
    )

    lines = None if progress else LogProgress(len(jobs), desc)  # for logs, without a bar
    timing, finished_n = Timing(), 0

    def finished(job: Job, result: dict) -> None:
        nonlocal finished_n
        recorder.finish(job)  # before the result: a recorded result always has its video
        log.append({**result, "method": cfg.method})
        finished_n += 1
        sittings.update(finished_n, timing.env_steps, timing.job_steps)
        bar.update()
        if lines:
            lines.update()

    engine = Engine(
        functools.partial(MjNavVectorEnv, cfg=sim, copy=False),  # each step consumed at once
        source,
        cfg.agent,
        cfg.loop,
        on_result=finished,
        on_step=recorder,
        timing=timing,
    )
    t0 = time.perf_counter()
    engine.run(jobs)
    bar.close()
    if jobs:  # (a rerun of a finished run has none: no sitting to log)
        sittings.update(finished_n, timing.env_steps, timing.job_steps, done=True)
    result = timing.summary(time.perf_counter() - t0)
    if part is not None:
        (out / f".timing.part{part}.json").write_text(json.dumps(result))
    return result


def run(cfg: EvaluateConfig) -> Path:
    """The evaluation into ``cfg.output`` (its shard's folder), which it holds while it runs: a
    second run on it refuses (mjnav.files.OutputLock)."""
    if cfg.report_only:
        with OutputLock(cfg.output, "evaluate report_only"):
            return merge_shards(cfg)
    out = Path(cfg.output)
    if cfg.num_shards > 1:
        out = out / f"shard{cfg.shard}"
    with OutputLock(out, "evaluate"):
        return _run(cfg, out)


def _run(cfg: EvaluateConfig, out: Path) -> Path:
    if cfg.method not in SOURCES:
        raise ConfigError(f"method={cfg.method!r}: use one of {', '.join(SOURCES)}")
    cfg.agent.goals.validate()
    cfg.loop.validate()
    if cfg.predict_every < 1:
        raise ConfigError(f"predict_every={cfg.predict_every} must be >= 1")
    inference_precision(cfg.precision)  # an unknown name fails here, not in every worker
    out.mkdir(parents=True, exist_ok=True)
    eps, scenes = _episodes(cfg)
    eps = [e for k, e in enumerate(eps) if k % cfg.num_shards == cfg.shard]
    log = ResultsLog(out)
    done = log.resume(eps)
    todo = [(e, s) for e in eps for s in cfg.oracle_stop if (e.episode_id, s) not in done]
    record = {(e.episode_id, s) for e in eps[: cfg.videos] for s in cfg.oracle_stop}
    if cfg.method == "l2m":  # a wrong checkpoint fails here, not in every worker
        load_ensemble(cfg.checkpoints, cfg.model)
    if own_stop_thresholds_used(cfg):  # the thresholds for the agent's labels
        stop, source = stop_for(
            cfg.agent.stop, cfg.segmentation, cfg.segmenter, cfg.stop_calibration
        )
        cfg.agent = replace(cfg.agent, stop=stop)
        cfg.stop_calibration = str(source or cfg.stop_calibration)
    (out / "config.json").write_text(json.dumps(asdict(cfg), indent=1, default=str))
    Recorder(out, category_palette()).sweep()
    houses = len({e.scene_id for e, _ in todo})
    workers = cfg.workers or min(len(os.sched_getaffinity(0)), max(houses, 1))
    t_start, sitting = time.perf_counter(), new_sitting()
    if workers <= 1 or houses <= 1:
        timings = [run_part(cfg, out, scenes, todo, record, None, None, cfg.progress, sitting)]
    else:
        parts = [p for p in split_by_house(todo, workers, lambda it: it[0].scene_id) if p]
        args = [
            (cfg, out, scenes, p, record, k, os.getpid(), cfg.progress, sitting)
            for k, p in enumerate(parts)
        ]
        run_workers(run_part, args)
        timings = []
        for k in range(len(parts)):
            f = out / f".timing.part{k}.json"
            timings.append(json.loads(f.read_text()))
            f.unlink()
    wall = time.perf_counter() - t_start
    results = log.merge_parts()
    timing_json = None
    steps = sum(t["env_steps"] for t in timings)
    jobs = sum(t.get("job_steps", t["env_steps"]) for t in timings)
    if steps:
        timing_json = {
            "wall_s": wall,
            "workers": len(timings),
            "env_steps": steps,
            "env_steps_per_s": steps / wall,
            # the episodes' steps: with shared prefixes one env-step serves both stop modes
            "job_steps": jobs,
            "job_steps_per_s": jobs / wall,
            "parted": {
                k: sum(t.get("parted", {}).get(k, 0) for t in timings)
                for k in ("own_stop", "oracle_stop")
            },
            "share": {
                k: float(np.mean([t["share"].get(k, 0) for t in timings]))
                for k in ("sim", "mapping", "planning")
            },
            "in_flight_mean": float(np.mean([t["in_flight_mean"] for t in timings])),
            # each process's own wall time: a shorter one idled its core at the end
            "workers_wall_s": [round(t["wall_s"], 1) for t in timings],
        }
        timing_json |= _earlier_timing(out, resumed=bool(done), wall_s=wall)
        # every sitting, also those stopped before their end (which wrote no timing.json)
        timing_json["sittings"] = sitting_times(out)
    report(out, cfg.method, results, timing_json)
    return out


def _earlier_timing(out: Path, resumed: bool, wall_s: float) -> dict:
    """A resumed run's timing keeps the finished earlier runs' (``earlier_runs``) and the wall
    time of all of them (``total_wall_s``; runs stopped before their end wrote none, so it is a
    lower bound then)."""
    path = out / "timing.json"
    earlier = []
    if resumed and path.exists():
        prev = json.loads(path.read_text())
        earlier = [*prev.pop("earlier_runs", []), prev]
        earlier[-1].pop("total_wall_s", None)
    return {
        "earlier_runs": earlier,
        "total_wall_s": wall_s + sum(t["wall_s"] for t in earlier),
    }


@hydra.main(version_base="1.3", config_path="../conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    t0 = time.perf_counter()
    out = run_tool(run, cfg)
    print((out / "table.md").read_text())
    print(f"done in {time.perf_counter() - t0:.0f} s; results, plots and videos in {out.resolve()}")


if __name__ == "__main__":
    sys.exit(main())
