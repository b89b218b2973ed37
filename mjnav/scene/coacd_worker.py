"""Child process for :func:`mjnav.scene.decompose.decompose`: ``python -m mjnav.scene.coacd_worker
in.npz out.npz '<kwargs json>'``. Kept tiny so a CoACD crash takes down only this process."""

from __future__ import annotations

import json
import sys

import numpy as np

from mjnav.scene.decompose import run_in_process


def main(argv: list[str]) -> int:
    src, dst, kwargs = argv[0], argv[1], json.loads(argv[2])
    with np.load(src) as data:
        parts = run_in_process(data["vertices"], data["faces"], kwargs)
    arrays = {f"v{i}": v for i, v in enumerate(parts)}
    with open(dst, "wb") as f:
        np.savez(f, count=len(parts), **arrays)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
