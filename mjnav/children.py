"""Child processes that never outlive their parent: a tool killed with ``kill -9`` leaves no
CoACD worker or render worker spinning at 100 % CPU."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time


def die_with_parent(
    parent_pid: int, deadline_s: float | None = None, kernel_signal: bool = False
) -> None:
    """Exit this process once ``parent_pid`` is no longer its parent (the parent died) or after
    ``deadline_s`` seconds: a watchdog thread checks every 0.2 s. ``kernel_signal`` also asks
    Linux to SIGKILL this process when the parent's thread that started it ends
    (``PR_SET_PDEATHSIG``) — for children that hold the GIL in native code, where the watchdog
    cannot run; only safe when that thread waits for the child, as ``subprocess.run`` does."""
    if kernel_signal and sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died already
        os._exit(1)
    t0 = time.monotonic()

    def watch() -> None:
        while True:
            time.sleep(0.2)
            late = deadline_s is not None and time.monotonic() - t0 > deadline_s
            if os.getppid() != parent_pid or late:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="die-with-parent").start()
