"""Calibrating the own stop on whole episodes (``tools/calibrate_stop_episodes.py``).

The window calibration (:mod:`policy.stop_calibration`) scores the evidence rule on single map
windows; an agent checks it at every step of an episode, and what counts is whether it fires
while the agent stands by a target and never anywhere else. This module replays rules on
episodes instead:

- An oracle-stop evaluation with ``task.oracle_register=departure`` and ``loop.stop_log=true``
  logs, at every step, the own stop's statistics for each target still looked for (points,
  share, best μ: :meth:`~policy.agent.MultiObjectAgent.stop_evidence`) and the targets whose view
  points the agent stands on. A target registers only as the agent steps off its view points, so
  until a rule fires the logged trajectory is the one an own-stop agent follows (the stop
  decision is the only thing the stop mode changes): a visit to a target's view points is the
  whole chance the own-stop agent gets there.
- :func:`replay_stop` runs a rule along such a log. Its first firing ends the episode
  (``wrong_stop``) unless the agent stands on a remaining target's view point (those targets are
  reached); a visit left without the rule firing is ``missed`` — the own-stop agent would go on
  looking, and may come back, which the log does not hold, so the replayed success is a lower
  bound there; :func:`replay_stop` with ``recover`` gives the other bound (such a visit's
  targets count as found again later, and the replay goes on, counting the rule's later wrong
  stops). After a correct stop the log's agent lingers until it steps off where an own-stop
  agent re-plans at once: the rest of the replay is an approximation, which a real own-stop run
  of the chosen rule measures.

Rules: the evidence thresholds (:class:`~policy.agent.StopConfig`) and ``persist``, the steps in
a row the thresholds must hold.
"""

from __future__ import annotations

import csv
import gzip
import io
import itertools
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjnav.errors import ConfigError
from mjnav.files import portable, write_atomic, write_json
from mjnav.stats import wilson_interval
from policy.agent import THRESHOLDS, StopConfig
from policy.stop_calibration import read_calibration, write_calibration

OUTCOMES = ("success", "wrong_stop", "missed", "ended")  # ended: the log's own failure


@dataclass
class EpisodeCalibrationConfig:
    """Schema of ``conf/calibrate_stop_episodes.yaml``."""

    # evaluation folders whose records carry ``stop_log`` (oracle stop, departure registration)
    logs: list[str] = field(default_factory=list)
    min_points: list[int] = field(
        default_factory=lambda: [1, 10, 20, 50, 100, 200, 400, 800, 1600, 3200]
    )
    min_share: list[float] = field(default_factory=lambda: [0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7])
    min_mu: list[float] = field(default_factory=lambda: [0.0, 0.1, 0.3, 0.5, 0.7, 0.9])
    persist: list[int] = field(default_factory=lambda: [1, 2, 3, 5])
    # which replayed success chooses the rule: lower (a visit left unstopped fails), upper (it
    # is found again later; the rule's wrong stops along the rest of the log count) or mean (their
    # midpoint). The upper bound alone favours rules that never fire (every visit "recovered"),
    # the lower one rules that fire readily (their wrong stops a real run makes later are not
    # replayed): mean weighs both
    objective: str = "mean"
    # stop calibration files whose rules are replayed too, for comparison (e.g. the window
    # calibration the evaluation reads by default, weights/<segmenter>.stop.json)
    compare: list[str] = field(default_factory=list)
    # write the best rule (highest replayed success; ties: the most demanding) as a stop
    # calibration file here (the evaluation's ``stop_calibration=``); empty: none
    write: str = ""
    output: str = "outputs/stop_calibration_episodes"


@dataclass
class EpisodeLog:
    """One episode's log as arrays: ``on`` (T, K) bool (stands on target k's view points),
    ``stats`` (T, K, 3) points / share / μ (NaN where the logging agent no longer looked for
    k), ``ended``: the logged run's failure (None: all registered)."""

    episode_id: str
    targets: list[int]
    on: np.ndarray
    stats: np.ndarray
    ended: str | None


def episode_log(record: dict) -> EpisodeLog:
    """An evaluation record with ``stop_log`` (:class:`~policy.engine.LoopConfig`) as arrays."""
    steps = record["stop_log"]
    ids = sorted({int(c) for _, per in steps for c, *_ in per} | {c for on, _ in steps for c in on})
    index = {c: k for k, c in enumerate(ids)}
    on = np.zeros((len(steps), len(ids)), bool)
    stats = np.full((len(steps), len(ids), 3), np.nan)
    for t, (here, per) in enumerate(steps):
        on[t, [index[c] for c in here]] = True
        for c, p, s, m in per:
            stats[t, index[int(c)]] = (p, s, m)
    return EpisodeLog(record["episode_id"], ids, on, stats, record.get("failure"))


def load_logs(folders: list[str]) -> list[EpisodeLog]:
    """The logged episodes of evaluation folders (``results.jsonl`` or ``results.jsonl.gz``);
    a clear error where a folder holds none."""
    logs = []
    for folder in folders:
        paths = [Path(folder) / n for n in ("results.jsonl", "results.jsonl.gz")]
        path = next((p for p in paths if p.exists()), None)
        if path is None:
            raise ConfigError(f"{folder}: no results.jsonl(.gz); run the logging evaluation first")
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt") as f:
            found = [episode_log(r) for r in map(json.loads, f) if "stop_log" in r]
        if not found:
            raise ConfigError(
                f"{path}: no record has a stop_log — run the evaluation with oracle_stop=[true] "
                "task.oracle_register=departure loop.stop_log=true"
            )
        logs.extend(found)
    return logs


def _passes(log: EpisodeLog, rule: dict) -> np.ndarray:
    """(T, K) whether the rule's thresholds hold for target k at step t (the agent's own
    :meth:`~policy.agent.StopConfig.passes`)."""
    stop = StopConfig(**{k: rule[k] for k in THRESHOLDS})
    with np.errstate(invalid="ignore"):  # NaN: not looked for, never passes
        return stop.passes(log.stats[..., 0], log.stats[..., 1], log.stats[..., 2])


def replay_stop(log: EpisodeLog, rule: dict, recover: bool = False) -> str:
    """The outcome of one episode under ``rule`` (thresholds and ``persist``): one of
    :data:`OUTCOMES` (see the module docstring). ``recover``: a visit left unstopped does not
    end the replay — its targets count as found again later (the other bound), the replay goes
    on along the log (its later wrong stops count), and an episode that then ends with every
    target reached or recovered is ``missed``."""
    passes = _passes(log, rule)
    persist = int(rule.get("persist", 1))
    remaining = np.ones(len(log.targets), bool)
    missed = False
    t, T = 0, len(log.on)
    while t < T:
        fire = passes[t:, :] & remaining  # the rule on the targets still looked for
        held = fire.any(1)
        if persist > 1:  # steps in a row, counted from t (a correct stop starts it again)
            count = np.cumsum(held)
            held = count - np.maximum.accumulate(np.where(held, 0, count)) >= persist
        t_fire = t + int(np.argmax(held)) if held.any() else T
        # a visit left without a stop: on at s - 1, off at s
        on = log.on[t:, :] & remaining
        left = on[:-1] & ~on[1:]
        t_left = t + 1 + int(np.argmax(left.any(1))) if left.any() else T
        if t_left <= t_fire and t_left < T:
            if not recover:
                return "missed"
            missed = True
            remaining &= ~left[t_left - t - 1]
            if not remaining.any():
                return "missed"
            t = t_left
            continue
        if t_fire >= T:
            break
        here = log.on[t_fire] & remaining
        if not here.any():
            return "wrong_stop"
        remaining &= ~here
        if not remaining.any():
            return "missed" if missed else "success"
        t = t_fire + 1
    return "ended" if log.ended else "missed"


def replay_rule(logs: list[EpisodeLog], rule: dict) -> dict:
    """One rule replayed on every log: the rule with its outcome counts, success (a visit left
    unstopped fails: the lower bound) and, with such visits recovered, ``success_if_recovered``
    and ``wrong_stop_if_recovered`` (the upper bound, and the wrong stops the rule makes along
    the rest of the logs)."""
    counts = dict.fromkeys(OUTCOMES, 0)
    upper = dict.fromkeys(OUTCOMES, 0)
    for log in logs:
        counts[replay_stop(log, rule)] += 1
        upper[replay_stop(log, rule, recover=True)] += 1
    return (
        rule
        | counts
        | {
            "success_if_recovered": upper["success"] + upper["missed"],
            "wrong_stop_if_recovered": upper["wrong_stop"],
            "episodes": len(logs),
            "success_rate": counts["success"] / len(logs),
        }
    )


def replay_grid(logs: list[EpisodeLog], cfg: EpisodeCalibrationConfig) -> list[dict]:
    """Every rule of the grid replayed on every log."""
    keys = (*THRESHOLDS, "persist")
    grid = itertools.product(cfg.min_points, cfg.min_share, cfg.min_mu, cfg.persist)
    return [replay_rule(logs, dict(zip(keys, values, strict=True))) for values in grid]


OBJECTIVES = ("lower", "mean", "upper")


def objective_value(g: dict, objective: str) -> float:
    """A replayed rule's success under ``objective``: lower (a visit left unstopped fails),
    upper (it is found again later), or mean (the two bounds' midpoint)."""
    lower, upper = g["success"], g["success_if_recovered"]
    return {"lower": lower, "upper": upper, "mean": (lower + upper) / 2}[objective]


def choose(grid: list[dict], objective: str = "mean") -> dict:
    """The rule with the highest replayed success under ``objective``; ties: the one asking
    the most evidence."""
    return max(
        grid,
        key=lambda g: (objective_value(g, objective), *(g[k] for k in (*THRESHOLDS, "persist"))),
    )


def calibrate_episodes(cfg: EpisodeCalibrationConfig, command: str = "") -> dict:
    """tools/calibrate_stop_episodes.py: replay the grid on ``cfg.logs``, write the record
    (``cfg.output``/calibration.json) and, with ``cfg.write``, the chosen rule."""
    if not cfg.logs:
        raise ConfigError("logs=[…] is empty: name the logging evaluation's folder(s)")
    if cfg.objective not in OBJECTIVES:
        raise ConfigError(f"objective={cfg.objective!r}: use one of {', '.join(OBJECTIVES)}")
    logs = load_logs(cfg.logs)
    grid = replay_grid(logs, cfg)
    chosen = choose(grid, cfg.objective)
    lo, hi = wilson_interval(chosen["success"], chosen["episodes"])
    up_lo, up_hi = wilson_interval(chosen["success_if_recovered"], chosen["episodes"])
    runs = []
    for folder in cfg.logs:
        conf = Path(folder) / "config.json"
        run_cfg = json.loads(conf.read_text()) if conf.exists() else {}
        runs.append(
            {"folder": folder}
            | {
                k: run_cfg.get(k)
                for k in (
                    "method",
                    "checkpoints",
                    "segmentation",
                    "segmenter",
                    "segmenter_min_confidence",
                    "episodes",
                    "predict_every",
                )
            }
        )
    compared = {
        path: replay_rule(logs, read_calibration(path)) | {"file": path} for path in cfg.compare
    }
    out = {
        "episodes": len(logs),
        "chosen": chosen
        | {"success_interval": [lo, hi], "success_if_recovered_interval": [up_lo, up_hi]},
        "compared": compared,
        "top": sorted(grid, key=lambda g: -objective_value(g, cfg.objective))[:20],
        "chosen_by": {
            "lower": "highest replayed success, a visit left unstopped failing (the lower bound)",
            "upper": "highest replayed success, a visit left unstopped recovered (the upper bound)",
            "mean": "highest midpoint of the replayed success's lower and upper bounds",
        }[cfg.objective],
        "runs": runs,
        "grid": grid,
    }
    if cfg.write:
        provenance = {
            "chosen_by": out["chosen_by"],
            "episodes": len(logs),
            "runs": runs,
            "date": time.strftime("%Y-%m-%d"),
            "command": command,
        }
        out["written"] = str(write_calibration(cfg.write, chosen, provenance))
    folder = Path(cfg.output)
    folder.mkdir(parents=True, exist_ok=True)
    record = {k: v for k, v in out.items() if k != "grid"} | {"config": vars(cfg)}
    write_json(folder / "calibration.json", portable(record))
    _write_grid(folder / "grid.csv", grid)
    return out


def _write_grid(path: Path, grid: list[dict]) -> None:
    """The replayed grid, one rule per line (written whole or not at all)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(grid[0]))
    writer.writeheader()
    writer.writerows(grid)
    write_atomic(path, buf.getvalue())
