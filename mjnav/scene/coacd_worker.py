"""Child process for :func:`mjnav.scene.decompose.decompose`: ``python -m mjnav.scene.coacd_worker
in.npz out.npz '<kwargs json>' parent_pid deadline_s``. Kept tiny so a CoACD crash takes down only this
process. It never outlives its parent (a ``kill -9`` of the tool) nor its deadline
(:func:`mjnav.children.die_with_parent`)."""

from __future__ import annotations

import json
import sys

import numpy as np

from mjnav.children import die_with_parent
from mjnav.scene.decompose import run_in_process


def main(argv: list[str]) -> int:
    # CoACD holds the GIL while it works: the kernel's signal, not the watchdog, stops it then
    die_with_parent(int(argv[3]), float(argv[4]), kernel_signal=True)
    src, dst, kwargs = argv[0], argv[1], json.loads(argv[2])
    with np.load(src) as data:
        parts = run_in_process(data["vertices"], data["faces"], kwargs)
    arrays = {f"v{i}": v for i, v in enumerate(parts)}
    with open(dst, "wb") as f:
        np.savez(f, count=len(parts), **arrays)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
