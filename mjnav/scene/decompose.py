"""Convex decomposition with CoACD: in a subprocess with a timeout, cached on disk.

CoACD can crash or hang on a bad mesh; running it in a child process turns either into a clear
:class:`DecompositionError` for that mesh alone. Results are cached under ``cache_dir`` by a hash
of the mesh and the settings, so a second conversion costs a file read.

Default settings (measured, see DESIGN.md): manifold pre-processing off for watertight meshes
(it dominated CoACD's time: 12–14 s → 0.15 s on a 72-triangle chair), a coarser resolution and
fewer MCTS iterations than CoACD's defaults; non-watertight meshes get ``preprocess_mode="on"``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from mjnav.errors import DecompositionError

DEFAULT_CACHE_DIR = Path(__file__).resolve().parents[2] / "scenes" / "cache" / "coacd"
TEMP_PREFIX = "mjnav-coacd-"  # + the owning process id: a folder of a dead process is stale


@dataclass
class CoacdConfig:
    """CoACD settings (passed to ``coacd.run_coacd``) plus how to run it."""

    threshold: float = 0.05  # concavity threshold, in units of the mesh's bounding-box diagonal
    resolution: int = 1000  # sampling resolution of the concavity metric
    mcts_iterations: int = 60
    mcts_nodes: int = 15
    mcts_max_depth: int = 2
    max_convex_hull: int = 24  # -1: no limit
    max_ch_vertex: int = 64  # vertices per hull (MuJoCo collides faster with small hulls)
    seed: int = 0
    preprocess_mode: str = "auto"  # "auto": "off" for watertight meshes, "on" otherwise
    timeout_s: float = 120.0
    cache_dir: str = ""  # empty: scenes/cache/coacd in the repository

    def coacd_kwargs(self, watertight: bool) -> dict:
        """The keyword arguments for ``coacd.run_coacd`` for a mesh of this watertightness."""
        kwargs = asdict(self)
        for key in ("timeout_s", "cache_dir"):
            kwargs.pop(key)
        if kwargs["preprocess_mode"] == "auto":
            kwargs["preprocess_mode"] = "off" if watertight else "on"
        return kwargs


def _coacd_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("coacd")
    except PackageNotFoundError:
        return "unknown"


def mesh_hash(mesh: trimesh.Trimesh, settings: dict) -> str:
    """A hash of the mesh's geometry (to 1 µm) and the decomposition settings."""
    h = hashlib.sha256()
    h.update(np.round(np.asarray(mesh.vertices, np.float64), 6).tobytes())
    h.update(np.asarray(mesh.faces, np.int64).tobytes())
    h.update(json.dumps(settings, sort_keys=True).encode())
    h.update(f"coacd-{_coacd_version()}".encode())
    return h.hexdigest()[:24]


def decompose(
    mesh: trimesh.Trimesh, config: CoacdConfig | None = None, name: str = "mesh"
) -> list[np.ndarray]:
    """Convex parts of ``mesh`` as a list of hull vertex arrays (V_i, 3), in the mesh's frame.

    Raises DecompositionError (naming ``name``) when CoACD fails, crashes or times out.
    """
    config = config or CoacdConfig()
    kwargs = config.coacd_kwargs(bool(mesh.is_watertight))
    cache_dir = Path(config.cache_dir) if config.cache_dir else DEFAULT_CACHE_DIR
    cached = cache_dir / f"{mesh_hash(mesh, kwargs)}.npz"
    if cached.exists():
        return _load_parts(cached)
    cache_dir.mkdir(parents=True, exist_ok=True)
    remove_stale_temp_dirs()
    with tempfile.TemporaryDirectory(prefix=f"{TEMP_PREFIX}{os.getpid()}-") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, vertices=mesh.vertices, faces=mesh.faces)
        _run_worker(src, dst, kwargs, config.timeout_s, name)
        parts = _load_parts(dst)
        if not parts:
            raise DecompositionError(f"CoACD returned no convex parts for {name}")
        partial = cached.with_suffix(f".{os.getpid()}.tmp.npz")
        os.replace(dst, partial)
        os.replace(partial, cached)
    return parts


def remove_stale_temp_dirs() -> None:
    """Delete the temp folders of decompositions whose process is gone (a tool killed with
    ``kill -9`` cannot clean up after itself)."""
    for folder in Path(tempfile.gettempdir()).glob(f"{TEMP_PREFIX}*"):
        pid = folder.name[len(TEMP_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _run_worker(src: Path, dst: Path, kwargs: dict, timeout_s: float, name: str) -> None:
    cmd = [
        sys.executable,
        "-m",
        "mjnav.scene.coacd_worker",
        str(src),
        str(dst),
        json.dumps(kwargs),
        str(os.getpid()),
        str(timeout_s + 5.0),  # its own deadline, should this process die without killing it
    ]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        raise DecompositionError(
            f"CoACD on {name} did not finish in {timeout_s:.0f} s; raise coacd.timeout_s, raise "
            "coacd.threshold (coarser parts) or simplify the mesh"
        ) from None
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        raise DecompositionError(
            f"CoACD failed on {name} (exit code {proc.returncode}): {' | '.join(tail)}; "
            "check that the mesh is a closed surface without degenerate faces"
        )


def _load_parts(path: Path) -> list[np.ndarray]:
    with np.load(path) as data:
        n = int(data["count"])
        return [np.asarray(data[f"v{i}"], dtype=float) for i in range(n)]


def run_in_process(vertices: np.ndarray, faces: np.ndarray, kwargs: dict) -> list[np.ndarray]:
    """Run CoACD here (the worker's body); returns hull vertex arrays."""
    import coacd

    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(vertices, faces), **kwargs)
    return [np.asarray(v, dtype=float) for v, _ in result if len(v) >= 4]


def points_inside_hulls(
    points: np.ndarray, hulls: list[np.ndarray], tol: float = 1e-9
) -> np.ndarray:
    """(P,) bool: whether each point lies in the union of the convex hulls."""
    inside = np.zeros(len(points), dtype=bool)
    for vertices in hulls:
        eq = ConvexHull(vertices).equations  # (F, 4): n·x + d <= 0 inside
        inside |= np.all(points @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)
    return inside


def points_inside_mesh(mesh: trimesh.Trimesh, points: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """(P,) bool: inside a closed mesh by its generalised winding number (no spatial index)."""
    tri = np.asarray(mesh.triangles)  # (F, 3, 3)
    out = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        a, b, c = (tri[None, :, k, :] - points[s : s + chunk, None, :] for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("pfi,pfi->pf", a, b) * lc
            + np.einsum("pfi,pfi->pf", b, c) * la
            + np.einsum("pfi,pfi->pf", c, a) * lb
        )
        winding = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
        out[s : s + chunk] = winding > 0.5
    return out


def symmetric_difference_fraction(
    mesh: trimesh.Trimesh, hulls: list[np.ndarray], samples: int = 20000, seed: int = 0
) -> float:
    """Monte-Carlo volume of (mesh Δ union of hulls) divided by the mesh's volume.

    The fidelity measure of a decomposition: 0 is exact; summing hull volumes would hide
    overlaps and gaps, this does not.
    """
    rng = np.random.default_rng(seed)
    lo = np.minimum(mesh.bounds[0], np.min([h.min(0) for h in hulls], axis=0))
    hi = np.maximum(mesh.bounds[1], np.max([h.max(0) for h in hulls], axis=0))
    pts = rng.uniform(lo, hi, size=(samples, 3))
    in_mesh = points_inside_mesh(mesh, pts)
    in_parts = points_inside_hulls(pts, hulls)
    box_volume = float(np.prod(hi - lo))
    return float(np.mean(in_mesh ^ in_parts) * box_volume / abs(mesh.volume))
