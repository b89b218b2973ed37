"""Two evaluation runs on the same episodes, compared episode by episode; prints JSON.

    python tools/compare_runs.py a=outputs/eval/predict_every/k1 b=outputs/eval/predict_every/k10

For each stop mode: the episodes both runs hold (paired by episode id), each metric's mean in
``a`` and ``b`` and the paired difference b − a with its 95 % bootstrap interval and verdict
(``higher`` / ``lower`` when the interval excludes 0, else ``not distinguishable``), and the
runs' env-steps/s from their timing.json.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.errors import ConfigError
from mjnav.stats import paired_difference
from mjnav.task.metrics import METRICS
from mjnav.task.report import read_results, result_key


@dataclass
class CompareRunsConfig:
    a: str = ""  # an evaluation output folder (results.jsonl)
    b: str = ""


ConfigStore.instance().store(name="compare_runs_schema", node=CompareRunsConfig)


def _records(folder: str) -> dict:
    path = Path(folder) / "results.jsonl"
    records = read_results(path)
    if not records:
        raise ConfigError(f"{path}: no results; run tools/evaluate.py with output={folder}")
    return {result_key(r): r for r in records}


def run(cfg: CompareRunsConfig) -> dict:
    a, b = _records(cfg.a), _records(cfg.b)
    shared = sorted(set(a) & set(b))
    if not shared:
        raise ConfigError(f"{cfg.a} and {cfg.b} share no episode; compare runs of one episode set")
    out: dict = {
        "a": cfg.a,
        "b": cfg.b,
        "only_a": len(set(a) - set(b)),
        "only_b": len(set(b) - set(a)),
    }
    for stop in sorted({s for _, s in shared}):
        keys = [k for k in shared if k[1] == stop]
        mode = {"n": len(keys)}
        for m in METRICS:
            xa, xb = [a[k][m] for k in keys], [b[k][m] for k in keys]
            mode[m] = {
                "a": sum(xa) / len(xa),
                "b": sum(xb) / len(xb),
                "b_minus_a": paired_difference(xb, xa),
            }
        out[f"oracle_stop={str(stop).lower()}"] = mode
    for name, folder in (("a", cfg.a), ("b", cfg.b)):
        timing = Path(folder) / "timing.json"
        if timing.exists():
            out[f"env_steps_per_s_{name}"] = json.loads(timing.read_text())["env_steps_per_s"]
    return out


@hydra.main(version_base="1.3", config_path="../conf", config_name="compare_runs")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
