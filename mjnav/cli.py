"""What every tool in ``tools/`` shares: turning a config into its dataclass and running it,
with mjnav's errors as one line on stderr (exit code 1) instead of a traceback."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue

from mjnav.errors import MjnavError
from mjnav.files import write_json

SWEEP_JOBS = "jobs.jsonl"  # a multirun's per-job outcomes, in its sweep folder
SWEEP_SUMMARY = "sweep_summary.json"
CODE_DIRS = ("mjnav", "mapping", "policy", "tools", "conf")


def _sweep_job():
    """(sweep folder, job number, overrides) of the Hydra job running now, or None outside a
    multirun."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        hc = HydraConfig.get()
    except (ImportError, ValueError):  # not under Hydra (a test calling run_tool directly)
        return None
    if hc.mode != RunMode.MULTIRUN:
        return None
    return Path(hc.sweep.dir), int(hc.job.num), list(hc.overrides.task)


def _record_job(status: str, error: str = "") -> None:
    job = _sweep_job()
    if job is None:
        return
    folder, num, overrides = job
    folder.mkdir(parents=True, exist_ok=True)
    line = {"job": num, "overrides": overrides, "status": status, "error": error}
    with open(folder / SWEEP_JOBS, "a") as f:  # one short append per job: safe side by side
        f.write(json.dumps(line) + "\n")


def run_tool(run: Callable[[Any], Any], cfg: DictConfig, usage: str = "") -> Any:
    """``run(OmegaConf.to_object(cfg))``; a bad-input error (mjnav's, a ValueError such as a
    policy parameter out of range, a missing file) prints ``error: …`` and exits with 1.
    ``MJNAV_TRACEBACK=1`` shows the traceback instead. A required key left unset names itself
    (and ``usage``, the tool's one-line usage, when given).

    In a multirun (``-m``), a job that fails — a bad override, a NaN loss, any exception —
    does not sink the sweep: its error goes to the sweep folder's ``jobs.jsonl`` and the job
    returns None, so the other jobs run and keep their results; :class:`SweepSummary` (a Hydra
    callback) then says which failed and why, and the sweep exits with 1."""
    in_sweep = _sweep_job() is not None
    try:
        out = run(OmegaConf.to_object(cfg))
    except MissingMandatoryValue as e:  # a required key (``???``) not given
        print(f"error: {e.full_key} is required{f': {usage}' if usage else ''}", file=sys.stderr)
        if in_sweep:
            _record_job("failed", f"{e.full_key} is required")
            return None
        sys.exit(1)
    except (MjnavError, ValueError, FileNotFoundError) as e:
        if os.environ.get("MJNAV_TRACEBACK"):
            raise
        print(f"error: {e}", file=sys.stderr)
        if in_sweep:
            _record_job("failed", f"{type(e).__name__}: {e}")
            return None
        sys.exit(1)
    except Exception as e:
        if not in_sweep:
            raise
        traceback.print_exc()
        _record_job("failed", f"{type(e).__name__}: {e}".splitlines()[0][:500])
        return None
    _record_job("completed")
    return out


class SweepSummary(Callback):
    """Hydra callback (``hydra.callbacks``): at a multirun's end, ``sweep_summary.json`` in its
    sweep folder (jobs completed and failed, with each failure's overrides and error), a line
    per failure on stderr, and exit code 1 when any job failed."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        folder = Path(config.hydra.sweep.dir)
        jobs = []
        if (folder / SWEEP_JOBS).exists():
            for line in (folder / SWEEP_JOBS).read_text().splitlines():
                try:
                    jobs.append(json.loads(line))
                except json.JSONDecodeError:
                    continue
        last = {j["job"]: j for j in jobs}  # a job rerun in a later sweep: its latest outcome
        failed = [j for _, j in sorted(last.items()) if j["status"] == "failed"]
        summary = {
            "jobs": len(last),
            "completed": sum(j["status"] == "completed" for j in last.values()),
            "failed": failed,
        }
        write_json(folder / SWEEP_SUMMARY, summary)
        print(
            f"sweep: {summary['completed']} of {summary['jobs']} jobs completed"
            + (f", {len(failed)} failed (see {folder / SWEEP_SUMMARY})" if failed else ""),
            file=sys.stderr,
        )
        for j in failed:
            print(f"  job {j['job']} ({' '.join(j['overrides'])}): {j['error']}", file=sys.stderr)
        if failed:
            sys.exit(1)


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def git_commit(short: bool = True) -> str:
    """The repository's commit (``unknown`` outside a git checkout), with ``+dirty`` when the
    code (mjnav/, mapping/, policy/, tools/, conf/) differs from it; records under runs/ that
    grow while a benchmark runs do not count."""
    import subprocess

    try:
        args = ["git", "rev-parse", *(["--short"] if short else []), "HEAD"]
        head = subprocess.run(args, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(
            ["git", "diff", "--quiet", "HEAD", "--", *CODE_DIRS], capture_output=True, check=False
        ).returncode
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty == 1 else "")


def machine_info() -> dict:
    """What a benchmark ran on."""
    import mujoco

    return {
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
    }


def record_header() -> dict:
    """The head of a benchmark's JSON record: the commit and the machine it ran on (what
    docs/benchmarks.md, :mod:`mjnav.benchmarks`, prints beside its numbers)."""
    return {"commit": git_commit(), "machine": machine_info()}


class LogProgress:
    """Progress for logs, where a tqdm bar is off (``progress=false``): one line per
    ``every`` of ``total`` (and the last), with the elapsed time and an estimate of the rest
    from the mean rate so far — a multi-hour run in a log says how far it is and when it ends.
    To stderr by default, as tqdm's bars: a tool's stdout stays its result (the benchmarks'
    JSON)."""

    def __init__(self, total: int, desc: str, every: float = 0.05, file=None, clock=None):
        self.total, self.desc, self.file = total, desc, file
        self.clock = clock or time.perf_counter
        self.step = max(1, round(total * every))
        self.done, self.t0 = 0, self.clock()

    def update(self, n: int = 1) -> None:
        before, self.done = self.done, self.done + n
        if self.total <= 0 or (
            self.done // self.step == before // self.step and self.done < self.total
        ):
            return
        elapsed = self.clock() - self.t0
        left = elapsed / self.done * (self.total - self.done)
        print(
            f"{self.desc}: {self.done}/{self.total} ({100 * self.done / self.total:.0f} %), "
            f"{elapsed / 60:.1f} min, ≈ {left / 60:.0f} min left",
            file=self.file or sys.stderr,
            flush=True,
        )
