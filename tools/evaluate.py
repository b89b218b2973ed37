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

The protocol — episode selection, sharding, worker processes, resuming, merging, timing — is
the library's (:mod:`policy.evaluation`, over :mod:`policy.engine`, :mod:`policy.maps` and
:mod:`policy.protocol`); this file wires mjnav's simulator, scene bundles and episode trackers
to it and writes the report (docs/policy.md: workers, threads, sharding).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.sim.envs import SimConfig
from mjnav.task.evaluation import episodes_and_scenes, simulator_parts
from mjnav.task.generate import EpisodesConfig
from mjnav.task.report import write_report
from mjnav.task.tracker import TaskConfig
from policy.evaluation import EvaluationConfig, Simulator, evaluate, merge, needs_rgb


@dataclass
class EvaluateConfig(EvaluationConfig):
    """Schema of ``conf/evaluate.yaml``: the protocol's settings and the simulator's."""

    episodes: str = ""  # an episodes file; empty: generate ``generate`` (cached)
    generate: EpisodesConfig = field(default_factory=lambda: EpisodesConfig(split="val"))
    scenes_dir: str = ""  # where the episodes' scenes are; empty: scenes/<split>
    sim: SimConfig = field(default_factory=lambda: SimConfig(num_workers=0))
    task: TaskConfig = field(default_factory=TaskConfig)


ConfigStore.instance().store(name="evaluate_schema", node=EvaluateConfig)


def run(cfg: EvaluateConfig) -> Path:
    if cfg.report_only:
        out, results = merge(cfg)
        write_report(out, cfg.method, results)
        return out
    cfg.task.validate()
    eps, scenes = episodes_and_scenes(cfg.episodes, cfg.generate, cfg.scenes_dir)
    sim = Simulator(**simulator_parts(cfg.sim, cfg.task, needs_rgb(cfg)))
    out, results, timing = evaluate(cfg, eps, scenes, sim, full_config=cfg)
    write_report(out, cfg.method, results, timing)
    return out


@hydra.main(version_base="1.3", config_path="../conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    t0 = time.perf_counter()
    out = run_tool(run, cfg)
    if out is None:  # a sweep's job that failed (recorded by run_tool)
        return
    print((out / "table.md").read_text())
    print(f"done in {time.perf_counter() - t0:.0f} s; results, plots and videos in {out.resolve()}")


if __name__ == "__main__":
    sys.exit(main())
