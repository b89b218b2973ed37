"""What every tool in ``tools/`` shares: turning a config into its dataclass and running it,
with mjnav's errors as one line on stderr (exit code 1) instead of a traceback."""

from __future__ import annotations

import os
import platform
import sys
import time
from collections.abc import Callable
from typing import Any

from omegaconf import DictConfig, OmegaConf

from mjnav.errors import MjnavError


def run_tool(run: Callable[[Any], Any], cfg: DictConfig) -> Any:
    """``run(OmegaConf.to_object(cfg))``; a bad-input error (mjnav's, a ValueError such as a
    policy parameter out of range, a missing file) prints ``error: …`` and exits with 1.
    ``MJNAV_TRACEBACK=1`` shows the traceback instead."""
    try:
        return run(OmegaConf.to_object(cfg))
    except (MjnavError, ValueError, FileNotFoundError) as e:
        if os.environ.get("MJNAV_TRACEBACK"):
            raise
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)


def machine_info() -> dict:
    """What a benchmark ran on."""
    import mujoco

    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "MUJOCO_GL": os.environ.get("MUJOCO_GL"),
    }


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
