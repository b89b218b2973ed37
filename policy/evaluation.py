"""The evaluation protocol (thesis 4.2.3) as library code: which episodes a run (or its shard)
does, what is already done, which worker process runs which houses, merging their results,
timing — around the batched engine (:mod:`policy.engine`), for any simulator.

The simulator comes in as a :class:`Simulator` of importable callables (an env factory, a house
loader, a tracker factory): spawned workers, joblib's processes and cluster jobs unpickle them
by name, so every entry point here works under any Hydra launcher (``basic``, ``joblib``,
``submitit_local``, ``submitit_slurm``). ``tools/evaluate.py`` only wires mjnav to it.

    evaluate(cfg, episodes, scenes, simulator)  # → the output folder, its records, its timing
    merge(cfg)                                  # report_only: the records of every shard

An output folder belongs to one run at a time (mjnav.files.OutputLock); a killed run is
resumed by running it again (results.jsonl and the workers' part files are read first).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from mapping.evaluate import load_ensemble
from mapping.models import inference_precision
from mjnav.children import die_with_parent
from mjnav.cli import LogProgress
from mjnav.errors import ConfigError
from mjnav.files import OutputLock, portable, write_json
from mjnav.task.report import unique_results
from policy.agent import AgentConfig
from policy.engine import Engine, Job, LoopConfig, Timing
from policy.maps import PREDICTION_POINTS, HouseTruth, MapSource, source_class
from policy.protocol import (
    Recorder,
    ResultsLog,
    SittingLog,
    new_sitting,
    run_workers,
    select_episodes,
    sitting_times,
    split_by_house,
)
from policy.stop_calibration import stop_for


@dataclass
class EvaluationConfig:
    """The protocol's settings (``tools/evaluate.py``'s schema adds the simulator's)."""

    # a registered map source (policy.maps.SOURCES): l2m — the ensemble's maps; l2m_perfect —
    # L2M with the ground truth's crop in the ensemble's place (its ceiling); frontier — the
    # projection only; oracle — the true map
    method: str = "l2m"
    # a folder of member*.pt (method=l2m): the baseline ensemble on L2M's data protocol, the
    # best measured for navigation (weights/README.md; the thesis's best: weights/l2m_best_paths)
    checkpoints: str = "weights/l2m_baseline_paths"
    model: dict = field(default_factory=dict)  # expected model config fields (e.g. lstm: true)
    segmentation: str = "learned"  # learned (the segmenter on RGB) or gt (simulator labels)
    # the fine-tuned segmenter (weights/README.md; table 4.3's rows name theirs in reproduce.sh)
    segmenter: str = "weights/segmenter_paths_more.pt"
    # > 0: the segmenter leaves void the pixels whose most likely class has a probability below
    # this (mapping.segmenter.Segmenter); the own stop then takes the calibration made for it,
    # <segmenter>.conf<value>.stop.json (tools/calibrate_stop.py segmenter_min_confidence=…)
    segmenter_min_confidence: float = 0.0
    # the own stop's thresholds that agent.stop leaves unset come from this calibration; empty:
    # the one stored beside the segmenter (<segmenter>.stop.json; weights/gt_labels.stop.json for
    # segmentation=gt), written by tools/calibrate_stop.py write=true
    stop_calibration: str = ""
    predict_every: int = 1  # the ensemble predicts every k steps (1: every step, the thesis)
    precision: str = "fp32"  # the networks' inference: fp32, or bf16 (≈ 2× faster with AMX)
    # where the agent observed labelled points, μ is revised by them, the prediction weighted
    # as this many points; null: μ is the fused prediction alone (the thesis)
    prediction_points: float | None = PREDICTION_POINTS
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
    agent: AgentConfig = field(default_factory=AgentConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)


def protocol_config(cfg: EvaluationConfig) -> EvaluationConfig:
    """The protocol's own fields of ``cfg`` (a tool's subclass) as an EvaluationConfig: what the
    workers get (importable wherever they are unpickled)."""
    return EvaluationConfig(**{f.name: getattr(cfg, f.name) for f in fields(EvaluationConfig)})


@dataclass
class Simulator:
    """What the protocol needs of a simulator. Every callable must be importable by name (a
    module-level function or class, or a functools.partial of one): workers unpickle them."""

    make_env: Callable[[list[str]], Any]  # the scene folders of a batch → a batched env
    open_house: Callable[[Path], tuple[Any, Any]]  # a scene folder → (its bundle, its goals)
    tracker: Callable[[Any, Any, bool], Any]  # (episode, goals, oracle_stop) → its task tracker
    camera_height_m: float
    palette: np.ndarray  # (C, 3) uint8 category colours of the videos


def output_folder(cfg: EvaluationConfig) -> Path:
    """Where this run (its shard) writes."""
    out = Path(cfg.output)
    return out / f"shard{cfg.shard}" if cfg.num_shards > 1 else out


def check(cfg: EvaluationConfig) -> type[MapSource]:
    """Refuse bad settings before any work (and before any worker starts); the method's class."""
    cls = source_class(cfg.method)
    cfg.agent.goals.validate()
    cfg.loop.validate()
    if cfg.predict_every < 1:
        raise ConfigError(f"predict_every={cfg.predict_every} must be >= 1")
    if not 0 <= cfg.shard < cfg.num_shards:
        raise ConfigError(f"shard={cfg.shard} must lie in 0..num_shards-1 ({cfg.num_shards})")
    inference_precision(cfg.precision)  # an unknown name fails here, not in every worker
    if cfg.loop.stop_log and (list(cfg.oracle_stop) != [True] or not cls.observes):
        raise ConfigError(
            "loop.stop_log=true logs the own stop's evidence along oracle-stop runs of a map "
            f"built from observations: set oracle_stop=[true] (got {list(cfg.oracle_stop)}) "
            f"and a method that observes (method={cfg.method!r})"
        )
    if cls.needs_ensemble:  # a wrong checkpoint fails here, not in every worker
        load_ensemble(cfg.checkpoints, cfg.model)
    return cls


def needs_rgb(cfg: EvaluationConfig) -> bool:
    """Whether the run's maps need RGB (a learned segmenter reading the agent's images)."""
    return cfg.segmentation == "learned" and source_class(cfg.method).observes


def own_stop_thresholds_used(cfg: EvaluationConfig) -> bool:
    """Whether the run's agents decide their own stops on observed evidence (the thresholds of
    ``agent.stop`` matter): a map built from observations, own-stop runs, the evidence rule."""
    return (
        source_class(cfg.method).observes
        and False in cfg.oracle_stop
        and cfg.agent.stop.rule == "evidence"
    )


def house_jobs(sim: Simulator, scene_dir: Path, items: list, record: set) -> list[Job]:
    """The engine's jobs for (episode, oracle_stop) pairs of one house."""
    bundle, goals = sim.open_house(scene_dir)
    truth = HouseTruth.from_bundle(bundle)
    return [
        Job.from_episode(
            ep,
            stop,
            str(scene_dir),
            sim.tracker(ep, goals, stop),
            truth,
            record=(ep.episode_id, stop) in record,
        )
        for ep, stop in items
    ]


def run_part(
    cfg: EvaluationConfig,
    sim: Simulator,
    out: Path,
    scenes: Path,
    todo: list,
    record: set,
    part: int | None,
    parent: int | None = None,
    sitting: str = "",
) -> dict:
    """One process's share: the (episode, oracle_stop) pairs ``todo``, whole houses; results
    appended to ``out``'s results log (its part file for ``part``), its progress to the
    sittings log (``sitting``: this run's id). Returns its timing (and, as a worker, also
    writes it to ``out/.timing.part<k>.json``)."""
    sittings = SittingLog(out, sitting or new_sitting(), part)
    if parent is not None:
        die_with_parent(parent)
        os.environ["LP_NUM_THREADS"] = "0"  # llvmpipe rasterises in this process's thread
    threads = cfg.threads or (1 if part is not None else 0)
    if threads:
        torch.set_num_threads(threads)
    source = source_class(cfg.method).from_config(cfg, sim.camera_height_m)
    jobs = []
    for scene in dict.fromkeys(e.scene_id for e, _ in todo):
        jobs += house_jobs(
            sim, scenes / scene, [(e, s) for e, s in todo if e.scene_id == scene], record
        )
    log, recorder = ResultsLog(out, part), Recorder(out, sim.palette)
    desc = f"evaluate {cfg.method}" + ("" if part is None else f" [{part}]")
    bar = tqdm(
        total=len(jobs), desc=desc, unit="episode", disable=not cfg.progress, position=part or 0
    )
    lines = None if cfg.progress else LogProgress(len(jobs), desc)  # for logs, without a bar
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
        sim.make_env,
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
        write_json(out / f".timing.part{part}.json", result, indent=None)
    return result


def evaluate(
    cfg: EvaluationConfig, episodes: list, scenes: Path, sim: Simulator, full_config: Any = None
) -> tuple[Path, list[dict], dict | None]:
    """Run (or resume) ``cfg``'s share of ``episodes`` (selected by ``per_combination`` /
    ``num_episodes`` / ``episode_ids`` before sharding) on the houses in ``scenes``, holding
    its output folder; returns the folder, every record in it and the timing (None when
    nothing was left to run). ``full_config`` (default ``cfg``) is written to config.json."""
    check(cfg)
    out = output_folder(cfg)
    with OutputLock(out, "evaluate"):
        return _evaluate(cfg, episodes, scenes, sim, out, full_config or cfg)


def select(cfg: EvaluationConfig, episodes: list) -> list:
    """The run's episodes: ``episode_ids``, or ``per_combination`` per target combination (at
    most ``num_episodes``); then this shard's share."""
    if cfg.episode_ids:
        eps = [e for e in episodes if e.episode_id in set(cfg.episode_ids)]
    else:
        eps = select_episodes(episodes, cfg.per_combination, cfg.num_episodes)
    return [e for k, e in enumerate(eps) if k % cfg.num_shards == cfg.shard]


def _evaluate(cfg, episodes, scenes, sim, out: Path, full_config) -> tuple:
    out.mkdir(parents=True, exist_ok=True)
    eps = select(cfg, episodes)
    log = ResultsLog(out)
    done = log.resume(eps)
    todo = [(e, s) for e in eps for s in cfg.oracle_stop if (e.episode_id, s) not in done]
    record = {(e.episode_id, s) for e in eps[: cfg.videos] for s in cfg.oracle_stop}
    if own_stop_thresholds_used(cfg):  # the thresholds for the agent's labels
        stop, path = stop_for(
            cfg.agent.stop,
            cfg.segmentation,
            cfg.segmenter,
            cfg.stop_calibration,
            cfg.segmenter_min_confidence,
        )
        cfg.agent = replace(cfg.agent, stop=stop)
        cfg.stop_calibration = str(path or cfg.stop_calibration)
        full_config.agent, full_config.stop_calibration = cfg.agent, cfg.stop_calibration
    write_json(out / "config.json", portable(asdict(full_config)), default=str)
    Recorder(out, sim.palette).sweep()
    houses = len({e.scene_id for e, _ in todo})
    workers = cfg.workers or min(len(os.sched_getaffinity(0)), max(houses, 1))
    t_start, sitting = time.perf_counter(), new_sitting()
    part_cfg = protocol_config(cfg)
    if workers <= 1 or houses <= 1:
        timings = [run_part(part_cfg, sim, out, scenes, todo, record, None, None, sitting)]
    else:
        parts = [p for p in split_by_house(todo, workers, lambda it: it[0].scene_id) if p]
        args = [
            (part_cfg, sim, out, scenes, p, record, k, os.getpid(), sitting)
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
    timing = None
    if sum(t["env_steps"] for t in timings):
        timing = run_timing(timings, wall) | earlier_timing(out, resumed=bool(done), wall_s=wall)
        # every sitting, also those stopped before their end (which wrote no timing.json)
        timing["sittings"] = sitting_times(out)
    return out, results, timing


def run_timing(timings: list[dict], wall: float) -> dict:
    """One run's timing from its processes' (``Timing.summary`` each) and its wall time."""
    steps = sum(t["env_steps"] for t in timings)
    jobs = sum(t.get("job_steps", t["env_steps"]) for t in timings)
    return {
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


def earlier_timing(out: Path, resumed: bool, wall_s: float) -> dict:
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


def merge(cfg: EvaluationConfig) -> tuple[Path, list[dict]]:
    """``report_only``: the records of ``output`` and its shard*/ folders together (a key twice
    is refused), holding the folder while it reads."""
    out = Path(cfg.output)
    with OutputLock(out, "evaluate report_only"):
        results = ResultsLog(out).records()
        for shard in sorted(out.glob("shard*")):
            results += ResultsLog(shard).records()
        unique_results(results, f"{out} and its shard*/ folders")
    if not results:
        raise ConfigError(f"no results.jsonl in {out} or {out}/shard*/; run the evaluation first")
    return out, results
