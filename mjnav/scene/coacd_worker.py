"""Child process for :func:`mjnav.scene.decompose.decompose`: ``python -m mjnav.scene.coacd_worker
in.npz out parent_pid deadline_s``: in.npz holds ``count`` meshes (``v<k>``, ``f<k>``) and their
CoACD keyword arguments (``kwargs``, a JSON list); mesh k's parts go to ``out<k>.npz``. Kept tiny so a CoACD crash takes down only this
process. It never outlives its parent (a ``kill -9`` of the tool) nor its deadline
(:func:`mjnav.children.die_with_parent`)."""

from __future__ import annotations

import json
import sys

import numpy as np

from mjnav.children import die_with_parent  # light: no trimesh or scipy (start-up 0.3 s, not 1.6)


def run_in_process(vertices: np.ndarray, faces: np.ndarray, kwargs: dict) -> list[np.ndarray]:
    """Run CoACD here; returns hull vertex arrays."""
    import coacd

    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(vertices, faces), **kwargs)
    return [np.asarray(v, dtype=float) for v, _ in result if len(v) >= 4]


def main(argv: list[str]) -> int:
    # CoACD holds the GIL while it works: the kernel's signal, not the watchdog, stops it then
    die_with_parent(int(argv[2]), float(argv[3]), kernel_signal=True)
    src, dst = argv[0], argv[1]
    with np.load(src) as data:
        jobs = json.loads(str(data["kwargs"]))
        for k in range(int(data["count"])):
            parts = run_in_process(data[f"v{k}"], data[f"f{k}"], jobs[k])
            arrays = {f"v{i}": v for i, v in enumerate(parts)}
            with open(f"{dst}{k}.npz", "wb") as f:
                np.savez(f, count=len(parts), **arrays)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
