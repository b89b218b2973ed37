"""The map-prediction dataset: windows of steps read from HDF5 (written by ``mjnav.datagen``),
with the model's inputs — projections accumulated over the window so far, and over the path's
steps before it when the file stores them (``history=true``) — computed here, not stored (L2M's
``get_acc_proj_grid``)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import asdict
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from mapping.projection import ProjectionConfig, accumulated_projection, visible_points
from mjnav.geometry import CAMERA_HEIGHT_M

CACHE_FORMAT = 2  # 2: class histograms stored sparse (the nonzero uint8 entries)

REQUIRED = ("depth", "semantic", "pose", "gt_semantic", "gt_occupancy")


class DatasetError(ValueError):
    """A map-data file that is missing, truncated or of the wrong shape."""


def check_file(path: str | Path, num_classes: int = 27) -> dict:
    """Open ``path`` read-only and check it; returns its attributes. DatasetError names the file
    and the problem."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(
            f"map data {path} does not exist; collect it with tools/collect_map_data.py"
        )
    try:
        with h5py.File(path, "r") as f:
            missing = [k for k in REQUIRED if k not in f]
            if missing:
                raise DatasetError(
                    f"map data {path} lacks {', '.join(missing)}; it is not a map-data file or is incomplete"
                )
            n = f["depth"].shape[0]
            for k in REQUIRED:
                if f[k].shape[0] != n:
                    raise DatasetError(
                        f"map data {path}: '{k}' holds {f[k].shape[0]} windows, depth {n}: truncated; recollect"
                    )
            attrs = dict(f.attrs)
            if int(attrs.get("num_classes", -1)) != num_classes:
                raise DatasetError(
                    f"map data {path} has {attrs.get('num_classes')} classes, the model {num_classes}"
                )
            s = int(attrs["crop_size"])
            if f["gt_semantic"].shape[2:] != (s, s):
                raise DatasetError(
                    f"map data {path}: ground truth is {f['gt_semantic'].shape[2:]}, crop_size says {s}"
                )
            attrs["windows"] = n
            return attrs
    except OSError as e:
        raise DatasetError(f"map data {path} is corrupt or truncated ({e}); recollect it") from None


def _projection_config(attrs: dict, num_classes: int) -> ProjectionConfig:
    return ProjectionConfig(
        size=int(attrs["crop_size"]),
        cell_m=float(attrs["crop_cell_m"]),
        camera_height_m=float(attrs.get("camera_height_m", CAMERA_HEIGHT_M)),
        num_classes=num_classes,
    )


def _frames(f: h5py.File, prefix: str, index, segmenter, path: Path):
    """Depth (float32), labels (int64) and poses of the steps ``f[prefix + field][index]``
    (``prefix`` "" for a window's steps, "history_" for those before it); the labels are the
    segmenter's of the stored RGB when one is given, else the simulator's."""
    depth = torch.from_numpy(f[prefix + "depth"][index].astype(np.float32))
    if segmenter is not None:
        if prefix + "rgb" not in f:
            raise DatasetError(
                f"{path} has no {'history ' if prefix else ''}RGB for the learned segmenter; "
                "collect with rgb=true"
            )
        rgb = torch.from_numpy(f[prefix + "rgb"][index])
        with torch.no_grad():
            labels = segmenter.labels(rgb.reshape(-1, *rgb.shape[-3:])).view(*depth.shape)
    else:
        labels = torch.from_numpy(f[prefix + "semantic"][index].astype(np.int64))
    return depth, labels, torch.from_numpy(f[prefix + "pose"][index])


def _window_inputs(
    f: h5py.File,
    k: int | slice,
    K: torch.Tensor,
    cfg: ProjectionConfig,
    segmenter: torch.nn.Module | None,
    path: Path,
    history: bool = True,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Accumulated projections (B, T, 3, S, S), (B, T, C, S, S) of window(s) ``k``; with
    ``history`` also over the steps the file stores before each window (if it does)."""
    depth, labels, poses = _frames(f, "", k, segmenter, path)
    if isinstance(k, int):
        depth, labels, poses = depth[None], labels[None], poses[None]
    before = None
    if history and "history_len" in f:
        rows = [k] if isinstance(k, int) else range(*k.indices(f["history_len"].shape[0]))
        before = [_history_frames(f, r, K, cfg, segmenter, path) for r in rows]
    return accumulated_projection(depth, K, labels, poses, cfg, before)


def _history_frames(f: h5py.File, r: int, K, cfg: ProjectionConfig, segmenter, path) -> list:
    """Window ``r``'s stored steps before it (``history=true`` files) as
    :func:`accumulated_projection`'s ``before``: (points, labels, pose) per step."""
    n = int(f["history_len"][r])
    if n == 0:
        return []
    depth, labels, poses = _frames(f, "history_", (r, slice(0, n)), segmenter, path)
    return [(*pts, poses[j]) for j, pts in enumerate(visible_points(depth, K, labels, cfg))]


def _segmenter_tag(segmenter: torch.nn.Module | None) -> str:
    """What identifies the labels the inputs were projected from."""
    if segmenter is None:
        return "gt"
    h = hashlib.sha256()
    for name, t in sorted(segmenter.state_dict().items()):
        h.update(name.encode())
        h.update(t.detach().cpu().numpy().tobytes())
    return "learned-" + h.hexdigest()[:16]


CHUNK_WINDOWS = 256  # windows per piece of an input cache's build


def input_cache(
    path: str | Path,
    segmenter: torch.nn.Module | None = None,
    num_classes: int = 27,
    root: str | Path | None = None,
    progress: bool = True,
    chunk_windows: int = CHUNK_WINDOWS,
    history: bool = True,
) -> Path:
    """The model inputs of every window of ``path``, computed once and stored beside it, so that
    the ensemble's members and epochs read them instead of re-projecting: the spatial class
    index per cell (uint8, dense) and the class histograms ×255 (uint8), sparse — only their
    nonzero entries (a flat index within the window, uint32, and the value): 64 kB per window in
    all on the val windows, 17× less than dense (most cells hold one class or none). Keyed by
    the data file (size, mtime), the labels' source, the projection config and, for a file
    with stored history read without it (``history=False``), that. Returns the cache folder.

    Built in pieces of ``chunk_windows`` windows, each written whole and renamed into a build
    folder, so an interrupted build goes on where it stopped; processes that ask for the same
    cache at once (the members of an ensemble trained side by side) share the pieces (a lock
    per piece) instead of each building it all. The last one merges them into the folder."""
    path = Path(path)
    attrs = check_file(path, num_classes)
    cfg = _projection_config(attrs, num_classes)
    key = _cache_key(path, cfg, segmenter, history)
    root = Path(root) if root else path.parent / f"{path.stem}.cache"
    folder = root / hashlib.sha256(key.encode()).hexdigest()[:16]
    if (folder / "key.json").exists():
        return folder
    build = root / f".{folder.name}.build"
    build.mkdir(parents=True, exist_ok=True)
    pieces = _build_pieces(
        path, attrs, cfg, segmenter, history, folder, build, chunk_windows, progress
    )
    if pieces is None:  # another process finished the cache meanwhile
        return folder
    with _locked(build / "merge.lock", True):
        if not (folder / "key.json").exists():
            _merge_pieces(pieces, root, folder, key)
    shutil.rmtree(build, ignore_errors=True)
    return folder


def _cache_key(
    path: Path, cfg: ProjectionConfig, segmenter: torch.nn.Module | None, history: bool
) -> str:
    """What an input cache of ``path`` is keyed by (JSON): see :func:`input_cache`."""
    st = path.stat()
    fields = {
        "file": str(path.resolve()),
        "size": st.st_size,
        "mtime_ns": st.st_mtime_ns,
        "labels": _segmenter_tag(segmenter),
        "projection": asdict(cfg),
        "format": CACHE_FORMAT,
    }
    if not history:  # (absent otherwise: the caches built before the option keep their key)
        fields["history"] = False
    return json.dumps(fields, sort_keys=True)


def _build_pieces(
    path: Path,
    attrs: dict,
    cfg: ProjectionConfig,
    segmenter: torch.nn.Module | None,
    history: bool,
    folder: Path,
    build: Path,
    chunk_windows: int,
    progress: bool,
) -> list[Path] | None:
    """The pieces, built here or by processes beside; in order, or None once ``folder`` exists."""
    n = int(attrs["windows"])
    starts = list(range(0, n, max(1, chunk_windows)))
    piece = lambda a: build / f"chunk_{a:08d}"  # noqa: E731
    from tqdm import tqdm

    bar = tqdm(total=n, desc="input cache", unit="window", disable=not progress)
    bar.update(sum(min(chunk_windows, n - a) for a in starts if piece(a).exists()))
    with h5py.File(path, "r") as f:
        build_piece = lambda a: _cache_piece(  # noqa: E731
            f, a, min(a + chunk_windows, n), cfg, attrs, segmenter, path, piece(a), bar, history
        )
        # first the pieces no one is building, then wait for (or take over) the others
        for wait in (False, True):
            for a in starts:
                if (folder / "key.json").exists():
                    bar.close()
                    return None
                if piece(a).exists():
                    continue
                with _locked(build / f"chunk_{a:08d}.lock", wait) as mine:
                    if mine and not piece(a).exists() and not (folder / "key.json").exists():
                        build_piece(a)
    bar.close()
    return [piece(a) for a in starts]


class _locked:
    """An exclusive ``flock`` on ``path`` (released when the holder exits or dies); ``wait``:
    block until it is free, else give up at once. ``as`` gives whether it is held."""

    def __init__(self, path: Path, wait: bool):
        self.path, self.wait, self.fh = path, wait, None

    def __enter__(self) -> bool:
        import fcntl

        self.fh = open(self.path, "a+")
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | (0 if self.wait else fcntl.LOCK_NB))
        except BlockingIOError:
            self.fh.close()
            self.fh = None
        return self.fh is not None

    def __exit__(self, *exc) -> None:
        if self.fh is not None:
            self.fh.close()  # (closing releases the lock)


def _cache_piece(f, a, b, cfg, attrs, segmenter, path, out: Path, bar, history: bool) -> None:
    """Windows ``a:b``'s inputs into the piece folder ``out`` (written whole, then renamed)."""
    K = torch.tensor(np.asarray(attrs["K"]), dtype=torch.float32)
    t, s = int(attrs["window"]), cfg.size
    spatial = np.zeros((b - a, t, s, s), np.uint8)
    offsets, index, value = np.zeros(b - a + 1, np.int64), [], []
    for c in range(a, b, 8):
        sp, se = _window_inputs(f, slice(c, min(c + 8, b)), K, cfg, segmenter, path, history)
        spatial[c - a : c - a + len(sp)] = sp.argmax(2).numpy().astype(np.uint8)
        q = (se * 255).round().to(torch.uint8).reshape(len(se), -1).numpy()
        for j, row in enumerate(q):
            idx = np.flatnonzero(row).astype(np.uint32)
            index.append(idx)
            value.append(row[idx])
            offsets[c - a + j + 1] = offsets[c - a + j] + len(idx)
        bar.update(len(sp))
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    np.save(tmp / "spatial.npy", spatial)
    np.save(tmp / "offsets.npy", offsets)
    np.save(tmp / "index.npy", np.concatenate(index) if index else np.zeros(0, np.uint32))
    np.save(tmp / "value.npy", np.concatenate(value) if value else np.zeros(0, np.uint8))
    os.replace(tmp, out)


def _merge_pieces(pieces: list[Path], root: Path, folder: Path, key: str) -> None:
    """The pieces, in order, as one cache folder (built in a temporary folder and renamed)."""
    first = np.load(pieces[0] / "spatial.npy", mmap_mode="r")
    n = sum(np.load(p / "spatial.npy", mmap_mode="r").shape[0] for p in pieces)
    tmp = root / f".{folder.name}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    spatial = np.lib.format.open_memmap(tmp / "spatial.npy", "w+", np.uint8, (n, *first.shape[1:]))
    offsets, at = [np.zeros(1, np.int64)], 0
    with open(tmp / "semantic_index.bin", "wb") as fi, open(tmp / "semantic_value.bin", "wb") as fv:
        for p in pieces:
            sp = np.load(p / "spatial.npy", mmap_mode="r")
            spatial[at : at + len(sp)] = sp
            offsets.append(np.load(p / "offsets.npy")[1:] + offsets[-1][-1])
            fi.write(np.load(p / "index.npy").tobytes())
            fv.write(np.load(p / "value.npy").tobytes())
            at += len(sp)
    spatial.flush()
    del spatial
    np.save(tmp / "semantic_offsets.npy", np.concatenate(offsets))
    (tmp / "key.json").write_text(key)
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(tmp, folder)


class CachedInputs:
    """The inputs of an :func:`input_cache` folder, read per window (memory-mapped)."""

    def __init__(self, folder: Path, num_classes: int):
        self.spatial = np.load(folder / "spatial.npy", mmap_mode="r")
        self.offsets = np.load(folder / "semantic_offsets.npy")
        size = int(self.offsets[-1])
        self.index = np.memmap(folder / "semantic_index.bin", np.uint32, "r", shape=(size,))
        self.value = np.memmap(folder / "semantic_value.bin", np.uint8, "r", shape=(size,))
        self.num_classes = num_classes

    def __getitem__(self, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        idx = torch.from_numpy(self.spatial[k].astype(np.int64))
        t, s, _ = idx.shape
        # contiguous: this torch build crashes in backward on permuted views
        spatial = torch.nn.functional.one_hot(idx, 3).permute(0, 3, 1, 2).float().contiguous()
        a, b = self.offsets[k], self.offsets[k + 1]
        semantic = torch.zeros(t * self.num_classes * s * s)
        semantic[torch.from_numpy(self.index[a:b].astype(np.int64))] = torch.from_numpy(
            self.value[a:b].astype(np.float32) / 255.0
        )
        return spatial, semantic.view(t, self.num_classes, s, s)


class MapWindows(Dataset):
    """Items: spatial (T, 3, S, S), semantic (T, C, S, S) accumulated projections, and targets
    occupancy (T, S, S), semantic (T, S, S) (long)."""

    def __init__(
        self,
        path: str | Path,
        indices: np.ndarray | None = None,
        num_classes: int = 27,
        segmenter: torch.nn.Module | None = None,
        cache: str | Path | None = None,
        history: bool = True,
    ):
        """``segmenter``: project its labels of the stored RGB (``segmentation=learned``)
        instead of the simulator's (``gt``). ``cache``: a folder made by :func:`input_cache`
        for this file and segmenter; the inputs are read from it instead of projected.
        ``history=False``: a file's stored history is not accumulated (the window's own views
        only; an ablation — and the cache must be built with the same setting)."""
        self.path = Path(path)
        self.segmenter = segmenter
        self.attrs = check_file(path, num_classes)
        self.indices = np.arange(self.attrs["windows"]) if indices is None else np.asarray(indices)
        self.K = torch.tensor(np.asarray(self.attrs["K"]), dtype=torch.float32)
        self.cfg = _projection_config(self.attrs, num_classes)
        self.cache = Path(cache) if cache else None
        self.history = history
        self._file: h5py.File | None = None
        self._cached: CachedInputs | None = None

    def __len__(self) -> int:
        return len(self.indices)

    @property
    def has_history(self) -> bool:
        """Whether the file stores steps before its windows (``history=true`` collections).
        (A handle of its own: the lazy one must stay unopened until the loader's workers.)"""
        with h5py.File(self.path, "r") as f:
            return "history_len" in f

    def _f(self) -> h5py.File:
        if self._file is None:  # opened lazily: one handle per DataLoader worker
            self._file = h5py.File(self.path, "r")
        return self._file

    def _inputs(self, k: int) -> tuple[torch.Tensor, torch.Tensor]:
        if self.cache is None:
            sp, se = _window_inputs(
                self._f(), k, self.K, self.cfg, self.segmenter, self.path, self.history
            )
            return sp[0], se[0]
        if self._cached is None:
            self._cached = CachedInputs(self.cache, self.cfg.num_classes)
        return self._cached[k]

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        f, k = self._f(), int(self.indices[i])
        spatial, semantic = self._inputs(k)
        return {
            "spatial": spatial,
            "semantic": semantic,
            "occupancy_target": torch.from_numpy(f["gt_occupancy"][k].astype(np.int64)),
            "semantic_target": torch.from_numpy(f["gt_semantic"][k].astype(np.int64)),
        }
