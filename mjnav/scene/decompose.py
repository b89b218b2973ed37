"""Convex decomposition with CoACD: in a subprocess with a timeout, cached on disk.

CoACD can crash or hang on a bad mesh; running it in a child process turns either into a clear
:class:`DecompositionError` for that mesh alone. Results are cached under ``cache_dir`` by a hash
of the mesh and the settings, so a second conversion costs a file read.

Default settings (measured, see DESIGN.md): manifold pre-processing off for watertight meshes
(it dominated CoACD's time: 12–14 s → 0.15 s on a 72-triangle chair), a coarser resolution and
fewer MCTS iterations than CoACD's defaults; non-watertight meshes get ``preprocess_mode="on"``.

``components=True`` (what the importer uses, :func:`decompose_components`): real furniture files
are mostly unions of separate, nearly convex pieces (legs, seat, back, handles) with open
bottoms. The mesh is split into its connected components; a component whose convex hull stays
within ``hull_tolerance_m`` of its surface becomes that hull (reduced to ``max_ch_vertex``
vertices), a flat one (a quad, a decal) a slab ``min_thickness_m`` thick, and only the rest goes
to CoACD — after its holes are closed by fans, so CoACD can skip its slow manifold
pre-processing — all of one mesh's pieces in one child process.
"""

from __future__ import annotations

import hashlib
import itertools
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
from mjnav.files import atomic_path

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
    # components=True: split first, hulls for near-convex pieces, CoACD for the rest (above)
    components: bool = False
    hull_tolerance_m: float = 0.02  # a piece whose hull adds at most this much becomes its hull
    min_thickness_m: float = 0.01  # flat pieces become slabs this thick
    # an open piece whose holes take more than this share of its area, or whose mean thickness
    # (2 × volume / area once closed) is under sheet_voxel_m, is a sheet (a blanket, a curtain):
    # boxes over its voxels; CoACD would treat it as a solid (it took 206 s on one blanket)
    sheet_hole_share: float = 0.25
    sheet_voxel_m: float = 0.03
    sheet_max_boxes: int = 32  # more: the voxels are doubled in size (up to 4×) to merge better

    def coacd_kwargs(self, watertight: bool) -> dict:
        """The keyword arguments for ``coacd.run_coacd`` for a mesh of this watertightness."""
        kwargs = asdict(self)
        for key in (
            "timeout_s",
            "cache_dir",
            "components",
            "hull_tolerance_m",
            "min_thickness_m",
            "sheet_hole_share",
            "sheet_voxel_m",
            "sheet_max_boxes",
        ):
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
    if config.components:
        return decompose_components(mesh, config, name)[0]
    return _coacd_many([mesh], config, name)[0]


def _coacd_many(
    meshes: list[trimesh.Trimesh], config: CoacdConfig, name: str, partial: bool = False
) -> list[list[np.ndarray] | None]:
    """CoACD's parts of each mesh: cached ones read, the others computed in one child process
    (smallest first). ``partial``: when ``config.timeout_s`` runs out, the meshes not done yet
    are None instead of a DecompositionError."""
    cache_dir = Path(config.cache_dir) if config.cache_dir else DEFAULT_CACHE_DIR
    jobs = [config.coacd_kwargs(bool(m.is_watertight)) for m in meshes]
    cached = [cache_dir / f"{mesh_hash(m, kw)}.npz" for m, kw in zip(meshes, jobs, strict=True)]
    out: list[list[np.ndarray] | None] = [_load_parts(c) if c.exists() else None for c in cached]
    todo = [k for k, parts in enumerate(out) if parts is None]
    if not todo:
        return out  # type: ignore[return-value]
    cache_dir.mkdir(parents=True, exist_ok=True)
    remove_stale_temp_dirs()
    with tempfile.TemporaryDirectory(prefix=f"{TEMP_PREFIX}{os.getpid()}-") as tmp:
        src = Path(tmp) / "in.npz"
        todo.sort(key=lambda k: len(meshes[k].faces))
        arrays = {}
        for j, k in enumerate(todo):
            arrays[f"v{j}"], arrays[f"f{j}"] = meshes[k].vertices, meshes[k].faces
        np.savez(src, count=len(todo), kwargs=json.dumps([jobs[k] for k in todo]), **arrays)
        try:
            _run_worker(src, Path(tmp) / "out", config.timeout_s, name)
        except DecompositionError:
            if not partial:
                raise
        for j, k in enumerate(todo):
            dst = Path(tmp) / f"out{j}.npz"
            if partial and not dst.exists():
                continue  # CoACD ran out of time before this one
            parts = _load_parts(dst)
            if not parts:
                raise DecompositionError(f"CoACD returned no convex parts for {name}")
            staged = cached[k].with_suffix(f".{os.getpid()}.tmp.npz")
            os.replace(dst, staged)
            os.replace(staged, cached[k])
            out[k] = parts
    return out  # type: ignore[return-value]


@dataclass
class Decomposition:
    """How :func:`decompose_components` treated a mesh's connected components."""

    components: int = 0
    hulls: int = 0  # pieces kept as their (reduced) hull
    flat: int = 0  # flat pieces made slabs
    flat_inside: int = 0  # of those, dropped: inside the other parts (decals)
    sheets: int = 0  # open sheets covered by voxel boxes
    coacd: int = 0  # pieces sent to CoACD
    closed: int = 0  # of those, made watertight by closing their holes
    timed_out: int = 0  # of those, not done in coacd.timeout_s (or CoACD failed): voxel boxes
    parts: int = 0  # convex parts in the result

    def as_dict(self) -> dict:
        return asdict(self)


def decompose_components(
    mesh: trimesh.Trimesh, config: CoacdConfig, name: str = "mesh"
) -> tuple[list[np.ndarray], Decomposition]:
    """Convex parts of ``mesh`` piece by piece (see the module docstring), and what was done;
    cached like CoACD's results (a second conversion reads one file)."""
    cache_dir = Path(config.cache_dir) if config.cache_dir else DEFAULT_CACHE_DIR
    settings = {k: v for k, v in asdict(config).items() if k != "cache_dir"}
    cached = cache_dir / f"pieces-{mesh_hash(mesh, settings)}.npz"
    if cached.exists():
        with np.load(cached) as data:
            report = Decomposition(**json.loads(str(data["report"])))
        return _load_parts(cached), report
    parts, report = _decompose_pieces(mesh, config, name)
    if report.timed_out:
        return parts, report  # not cached: a later run (more time, a faster machine) retries
    cache_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(cached) as staged, open(staged, "wb") as f:
        arrays = {f"v{i}": v for i, v in enumerate(parts)}
        np.savez(f, count=len(parts), report=json.dumps(report.as_dict()), **arrays)
    return parts, report


def _decompose_pieces(
    mesh: trimesh.Trimesh, config: CoacdConfig, name: str
) -> tuple[list[np.ndarray], Decomposition]:
    report = Decomposition()
    parts: list[np.ndarray] = []
    slabs: list[np.ndarray] = []
    rest: list[trimesh.Trimesh] = []
    for piece in mesh.split(only_watertight=False):
        report.components += 1
        slab = flat_slab(piece, config.min_thickness_m)
        if slab is not None:
            slabs.append(slab)
            report.flat += 1
            continue
        hull = piece.convex_hull
        if hull_gap_m(piece, hull) <= config.hull_tolerance_m:
            parts.append(reduce_hull(hull.vertices, config.max_ch_vertex))
            report.hulls += 1
            continue
        closed = close_holes(piece)
        patch_share = 1.0 - piece.area / max(closed.area, 1e-12)
        thickness = 2 * abs(closed.volume) / max(closed.area, 1e-12) if closed.is_watertight else 0
        if not piece.is_watertight and (
            patch_share > config.sheet_hole_share or thickness < config.sheet_voxel_m
        ):
            parts.extend(voxel_boxes(piece, config.sheet_voxel_m, config.sheet_max_boxes))
            report.sheets += 1
            continue
        report.closed += int(closed.is_watertight and not piece.is_watertight)
        rest.append(closed)
    report.coacd = len(rest)
    for piece, hulls in zip(rest, _coacd_many(rest, config, name, partial=True), strict=True):
        if hulls is None:  # out of time: boxes over its voxels instead
            hulls = voxel_boxes(piece, config.sheet_voxel_m, config.sheet_max_boxes)
            report.timed_out += 1
        parts.extend(hulls)
    for slab in slabs:  # a decal on a surface adds nothing: only the slabs that stick out stay
        if not parts or not points_inside_hulls(slab, parts, tol=config.min_thickness_m).all():
            parts.append(slab)
        else:
            report.flat_inside += 1
    report.parts = len(parts)
    return parts, report


def flat_slab(piece: trimesh.Trimesh, thickness_m: float) -> np.ndarray | None:
    """The vertices of a slab ``thickness_m`` thick around ``piece`` if it is flat (its points
    span less than that across their thinnest direction); None otherwise. A piece flat in more
    than one direction (a line, a point) is thickened in each: the slab is always solid."""
    v = np.asarray(piece.vertices, float)
    if len(v) == 0:
        return None
    centre = v.mean(0)
    _, sing, axes = np.linalg.svd(v - centre, full_matrices=False)
    normal = axes[-1]
    spread = float(np.ptp((v - centre) @ normal))
    if len(v) >= 4 and spread >= thickness_m and len(sing) == 3 and sing[-1] > 1e-9:
        return None
    offset = normal * (thickness_m / 2)
    slab = np.vstack([v + offset, v - offset])
    return slab if is_solid(slab) else thicken(slab, thickness_m)


def thicken(vertices: np.ndarray, thickness_m: float) -> np.ndarray:
    """``vertices`` (V, 3) made a solid: along each principal direction in which they span less
    than ``thickness_m`` (one for a sheet, two for a line, three for a point), offset ± half of
    it — the convex hull of the result has a volume, so qhull and MuJoCo accept it."""
    v = np.asarray(vertices, float).reshape(-1, 3)
    centre = v.mean(0)
    _, _, axes = np.linalg.svd(v - centre, full_matrices=True)
    spans = np.ptp((v - centre) @ axes.T, axis=0) if len(v) > 1 else np.zeros(3)
    out = v
    for axis, span in zip(axes, spans, strict=True):
        if span < thickness_m:
            offset = axis * (thickness_m - span) / 2
            out = np.vstack([out + offset, out - offset])
    return out


def is_solid(vertices: np.ndarray, min_thickness_m: float = 1e-4) -> bool:
    """Whether points span a volume (at least ``min_thickness_m`` across every principal
    direction): the convex parts qhull and MuJoCo's mesh compiler accept."""
    v = np.asarray(vertices, float).reshape(-1, 3)
    if len(v) < 4 or not np.isfinite(v).all():
        return False
    centre = v.mean(0)
    _, _, axes = np.linalg.svd(v - centre, full_matrices=True)
    return bool(np.ptp((v - centre) @ axes.T, axis=0).min() >= min_thickness_m)


def hull_gap_m(piece: trimesh.Trimesh, hull: trimesh.Trimesh, samples: int = 512) -> float:
    """How far the convex hull reaches beyond ``piece``: the largest distance from a point of the
    hull's surface (its vertices and ``samples`` random points) to the piece's surface, m."""
    pts = np.vstack([hull.vertices, trimesh.sample.sample_surface(hull, samples, seed=0)[0]])
    return float(surface_distance(piece, pts).max())


def surface_distance(
    mesh: trimesh.Trimesh, points: np.ndarray, chunk: int = 2_000_000
) -> np.ndarray:
    """(P,) distance from each point to the nearest point of ``mesh``'s triangles, m: exact
    (every point against every triangle, in chunks) up to 4,000 triangles; above that against
    the 32 triangles whose centroids are nearest (exact for the meshes furniture comes as)."""
    tri = np.asarray(mesh.triangles)
    if len(tri) > 4000:
        from scipy.spatial import cKDTree

        _, near = cKDTree(tri.mean(1)).query(points, k=32)
        cand = tri[near.reshape(-1)]
        pts = np.repeat(points, 32, axis=0)
        closest = trimesh.triangles.closest_point(cand, pts)
        return np.linalg.norm(closest - pts, axis=1).reshape(len(points), 32).min(1)
    out = np.empty(len(points))
    step = max(1, chunk // max(len(tri), 1))
    for s in range(0, len(points), step):
        p = points[s : s + step]
        pts = np.repeat(p, len(tri), axis=0)
        closest = trimesh.triangles.closest_point(np.tile(tri, (len(p), 1, 1)), pts)
        out[s : s + step] = np.linalg.norm(closest - pts, axis=1).reshape(len(p), -1).min(1)
    return out


def reduce_hull(vertices: np.ndarray, budget: int) -> np.ndarray:
    """At most ``budget`` of a hull's vertices: the extreme ones along 8 × budget evenly spread
    directions (so the extents survive and only rounding is lost), thinned by farthest-point
    sampling when more than ``budget`` remain; all of them when there are few enough."""
    v = np.asarray(vertices, float)
    if budget <= 0 or len(v) <= budget:
        return v
    n = 8 * budget
    k = np.arange(n) + 0.5  # a Fibonacci sphere of n directions
    phi, z = np.pi * (1 + 5**0.5) * k, 1 - 2 * k / n
    r = np.sqrt(1 - z**2)
    dirs = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    extremes = v[np.unique(np.argmax((v - v.mean(0)) @ dirs.T, axis=0))]
    if len(extremes) <= budget:
        return extremes
    chosen = [int(np.argmax(np.linalg.norm(extremes - v.mean(0), axis=1)))]
    dist = np.linalg.norm(extremes - extremes[chosen[0]], axis=1)
    while len(chosen) < budget:
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, np.linalg.norm(extremes - extremes[chosen[-1]], axis=1))
    return extremes[chosen]


def voxel_boxes(piece: trimesh.Trimesh, pitch_m: float, max_boxes: int = 0) -> list[np.ndarray]:
    """The voxels ``pitch_m`` wide that the piece's surface passes through (found from its
    vertices and ≈ 16 random surface points per voxel face's area) or whose centre is inside it
    (winding number, so an open-bottomed solid fills), merged greedily into axis-aligned boxes;
    each box as its 8 corners. With ``max_boxes``: voxels twice as large while there are more
    boxes than that (at most 4× ``pitch_m``)."""
    count = int(min(400_000, 16 * piece.area / pitch_m**2)) + 1
    points = np.vstack([piece.vertices, trimesh.sample.sample_surface(piece, count, seed=0)[0]])
    lo, base = points.min(0), pitch_m
    while True:
        idx = np.floor((points - lo) / pitch_m).astype(int)
        occupied = np.zeros(idx.max(0) + 1, bool)
        occupied[tuple(idx.T)] = True
        empty = np.argwhere(~occupied)
        if len(empty):  # the inside of a solid with holes (winding number) fills in too
            inside = points_inside_mesh(piece, (empty + 0.5) * pitch_m + lo)
            occupied[tuple(empty[inside].T)] = True
        boxes = box_cover_best(occupied)
        if not max_boxes or len(boxes) <= max_boxes or pitch_m >= 3.99 * base:
            break
        pitch_m *= 2
    corners = []
    for a, b in boxes:
        a, b = lo + np.asarray(a) * pitch_m, lo + np.asarray(b) * pitch_m
        corners.append(
            np.array([[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])])
        )
    return corners


def box_cover_best(occupied: np.ndarray) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """:func:`box_cover` along whichever order of the axes gives the fewest boxes (a sheet lying
    flat merges into few boxes only when its runs go along the sheet)."""
    best = None
    for order in itertools.permutations(range(3)):
        back = np.argsort(order)
        boxes = [
            (tuple(np.asarray(a)[back]), tuple(np.asarray(b)[back]))
            for a, b in box_cover(np.transpose(occupied, order))
        ]
        if best is None or len(boxes) < len(best):
            best = boxes
    return best


def box_cover(occupied: np.ndarray) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Boxes (lo, hi index corners, hi exclusive) covering exactly the True cells of a 3-D array:
    runs along the last axis, merged with identical runs of the next rows, then with identical
    rectangles of the next layers (greedy)."""
    rects: dict[tuple[int, int, int, int], int] = {}  # open (r0, r1, c0, c1) → first layer
    boxes = []
    for z in range(occupied.shape[0] + 1):
        now = set(merge_cells(occupied[z])) if z < occupied.shape[0] else set()
        for rect in [r for r in rects if r not in now]:
            z0 = rects.pop(rect)
            boxes.append(((z0, rect[0], rect[2]), (z, rect[1], rect[3])))
        for rect in now:
            rects.setdefault(rect, z)
    return boxes


def merge_cells(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of a 2-D array by rectangles (r0, r1, c0, c1), ends exclusive: each
    row's runs, merged with the identical runs of the rows below (greedy)."""
    rects, open_runs = [], {}
    for r in range(occupied.shape[0] + 1):
        row = occupied[r] if r < occupied.shape[0] else np.zeros(occupied.shape[1], bool)
        d = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
        runs = set(
            zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True)
        )
        for run in [k for k in open_runs if k not in runs]:
            rects.append((open_runs.pop(run), r, *run))
        for run in runs:
            open_runs.setdefault(run, r)
    return rects


def close_holes(piece: trimesh.Trimesh) -> trimesh.Trimesh:
    """``piece`` with each loop of boundary edges closed by a fan around the loop's centroid
    (oriented like its neighbours); the piece itself when it has no boundary."""
    faces = np.asarray(piece.faces)
    n = len(piece.vertices)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    boundary = edges[~np.isin(edges[:, 0] * n + edges[:, 1], edges[:, 1] * n + edges[:, 0])]
    if len(boundary) == 0:
        return piece
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    loops, loop_of_edge = np.unique(label[boundary[:, 0]], return_inverse=True)
    centres = np.array(
        [piece.vertices[np.unique(boundary[loop_of_edge == k])].mean(0) for k in range(len(loops))]
    )
    fans = np.column_stack([boundary[:, 1], boundary[:, 0], n + loop_of_edge])
    return trimesh.Trimesh(
        np.vstack([piece.vertices, centres]), np.vstack([faces, fans]), process=False
    )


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


def _run_worker(src: Path, dst: Path, timeout_s: float, name: str) -> None:
    cmd = [
        sys.executable,
        "-m",
        "mjnav.scene.coacd_worker",
        str(src),
        str(dst),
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


def points_inside_hulls(
    points: np.ndarray, hulls: list[np.ndarray], tol: float = 1e-9
) -> np.ndarray:
    """(P,) bool: whether each point lies in the union of the convex hulls."""
    inside = np.zeros(len(points), dtype=bool)
    for vertices in hulls:
        if not is_solid(vertices):  # a flat or collinear part holds no volume
            continue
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
    overlaps and gaps, this does not. Inside the mesh means a winding number > 0.5, and its
    volume is counted by the same samples, so open meshes (holes, missing bottoms) are measured
    too.
    """
    rng = np.random.default_rng(seed)
    lo = np.minimum(mesh.bounds[0], np.min([h.min(0) for h in hulls], axis=0))
    hi = np.maximum(mesh.bounds[1], np.max([h.max(0) for h in hulls], axis=0))
    pts = rng.uniform(lo, hi, size=(samples, 3))
    in_mesh = points_inside_mesh(mesh, pts)
    in_parts = points_inside_hulls(pts, hulls)
    return float(np.sum(in_mesh ^ in_parts) / max(int(in_mesh.sum()), 1))


def footprint_agreement(
    mesh: trimesh.Trimesh,
    hulls: list[np.ndarray],
    cell_m: float = 0.05,
    band_m: tuple[float, float] = (0.05, 1.0),
) -> dict:
    """How the parts' footprint on a navigation grid of ``cell_m`` compares with the mesh's, as
    the navigation grid sees them: a cell counts when the vertical line through its centre meets
    the parts (or the mesh's surface or inside) within the height band ``band_m`` above the
    mesh's bottom. Returns their IoU and the cells only the parts block (extra) or only the
    mesh does (missing)."""
    from mjnav.scene.columns import column_intervals, hull_equations

    z0 = float(mesh.bounds[0, 2])
    band = (z0 + band_m[0], z0 + band_m[1])
    lo = np.minimum(mesh.bounds[0], np.min([h.min(0) for h in hulls], axis=0))[:2] - cell_m
    hi = np.maximum(mesh.bounds[1], np.max([h.max(0) for h in hulls], axis=0))[:2] + cell_m
    shape = tuple(int(v) for v in np.ceil((hi - lo) / cell_m)[::-1])
    rr, cc = np.indices(shape)
    xy = np.column_stack([cc.ravel() + 0.5, rr.ravel() + 0.5]) * cell_m + lo
    parts = np.zeros(len(xy), bool)
    for vertices in hulls:
        bottom, top = column_intervals(hull_equations(vertices), xy)
        parts |= (bottom <= top) & (bottom < band[1]) & (top > band[0])
    visual = _mesh_columns(mesh, xy, band)
    union = int((parts | visual).sum())
    return {
        "iou": round(float((parts & visual).sum() / max(union, 1)), 4),
        "extra_cells": int((parts & ~visual).sum()),
        "missing_cells": int((visual & ~parts).sum()),
        "cells": int(visual.sum()),
    }


def _mesh_columns(mesh: trimesh.Trimesh, xy: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """(P,) bool: the vertical line at each ``xy`` meets the mesh's surface between heights
    ``band``, or passes inside it there (winding number at three heights)."""
    hit = np.zeros(len(xy), bool)
    for a, b, c in np.asarray(mesh.triangles):
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        if hi[2] < band[0] or lo[2] > band[1]:
            continue
        near = np.flatnonzero(np.all((xy >= lo[:2]) & (xy <= hi[:2]), axis=1) & ~hit)
        if not len(near):
            continue
        p = xy[near]
        m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
        if abs(np.linalg.det(m)) < 1e-12:
            continue  # a vertical triangle: its edges' neighbours see it
        u, v = np.linalg.solve(m, (p - a[:2]).T)
        z = a[2] + u * (b[2] - a[2]) + v * (c[2] - a[2])
        inside = (u >= 0) & (v >= 0) & (u + v <= 1) & (z >= band[0]) & (z <= band[1])
        hit[near[inside]] = True
    for z in np.linspace(band[0], band[1], 3):
        todo = np.flatnonzero(~hit)
        if len(todo):
            pts = np.column_stack([xy[todo], np.full(len(todo), z)])
            hit[todo[points_inside_mesh(mesh, pts)]] = True
    return hit
