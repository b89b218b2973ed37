"""What every tool in ``tools/`` shares: turning a config into its dataclass and running it,
with mjnav's errors as one line on stderr (exit code 1) instead of a traceback."""

from __future__ import annotations

import os
import platform
import sys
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
