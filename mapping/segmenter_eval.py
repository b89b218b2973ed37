"""Segmenters evaluated on the same frames, paired (``tools/eval_segmenter.py``).

Every segmenter labels the same RGB frames — whole windows of a map-data file collected with
``rgb=true``, chosen by a seed — and is scored against the simulator's labels: per-class IoU of
the confusion matrix pooled over all frames (TP / (truth + predicted − TP); a class absent from
the frames' truth has none), with a 95 % cluster-bootstrap interval over houses (frames of one
house are not independent), for every class and as means over the five target classes
(``mjnav.categories.TARGET_CATEGORIES``) and over L2M's nine semantic classes present. With two
or more segmenters, each is compared with the first (or ``baseline``): the paired difference
of every per-class IoU, resampling the same houses on both sides.

The per-house confusion matrices are written beside the JSON (``<name>_confusion.npz``), so any
other statistic can be computed from them later without labelling the frames again.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from mapping.evaluate import window_houses
from mapping.export import file_sha256
from mapping.metrics import (
    L2M_SEMANTIC_CLASSES,
    confusion,
    per_class,
    resampled_sums,
    sum_by_group,
)
from mapping.segmenter import load_segmenter, read_windows
from mjnav.categories import CATEGORIES, CATEGORY_ID, TARGET_CATEGORIES
from mjnav.errors import ConfigError
from mjnav.files import portable, write_json
from mjnav.stats import resampled_difference


@dataclass
class SegEvalConfig:
    """Schema of ``conf/eval_segmenter.yaml``."""

    # name → segmenter checkpoint; the first is the baseline unless ``baseline`` names another
    # (on the command line ``+segmenters={name: path}`` adds to these)
    segmenters: dict[str, str] = field(
        default_factory=lambda: {"segmenter_paths": "weights/segmenter_paths.pt"}
    )
    baseline: str = ""
    data: str = "outputs/map_data/val_paths.h5"  # map-data file collected with rgb=true
    frames: int = 3000  # whole windows up to this many frames, a seeded choice (0: all)
    seed: int = 0
    batch_size: int = 32
    num_threads: int = 0
    output: str = "outputs/segmenter_eval/eval.json"


def read_frames(path: str | Path, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """(rgb (N, H, W, 3), labels (N, H, W), house of each frame, window indices) of whole
    windows of ``path`` up to ``n`` frames (seeded; 0: all), in file order."""
    rgb, sem, pick = read_windows(path, n, np.random.default_rng(seed))
    return rgb, sem, np.repeat(window_houses(path, pick), len(rgb) // len(pick)), pick


def house_confusions(
    labeller: Callable[[torch.Tensor], torch.Tensor],
    rgb: np.ndarray,
    sem: np.ndarray,
    houses: np.ndarray,
    batch_size: int = 32,
) -> np.ndarray:
    """(houses, C, C) confusion counts (rows = truth) of ``labeller``'s labels per house, in
    ``np.unique(houses)`` order."""
    c = len(CATEGORIES)
    per_frame = []
    for s in range(0, len(rgb), batch_size):
        pred = labeller(torch.from_numpy(rgb[s : s + batch_size])).cpu().numpy()
        truth = sem[s : s + batch_size].astype(np.int64)
        per_frame += [confusion(p, y, c) for p, y in zip(pred, truth, strict=True)]
    return sum_by_group(np.stack(per_frame), houses).astype(np.int64)


def _iou(cms: np.ndarray) -> np.ndarray:
    """Per-class IoU of each of (B, C, C) confusion matrices (NaN where the truth lacks it)."""
    return np.where(cms.sum(-1) > 0, per_class(cms)["iou"], np.nan)


SUMMARIES = {
    "target_classes": list(TARGET_CATEGORIES),
    "l2m_classes": list(L2M_SEMANTIC_CLASSES),
}


def _statistics(per_house: np.ndarray) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """Name → statistic of resampled houses: per-class IoU, and the summaries' mean IoU over
    the classes of each that the frames hold."""
    present = per_house.sum((0, 2)) > 0
    stats = {
        name: (lambda idx, i=CATEGORY_ID[name]: _iou(resampled_sums(per_house, idx))[:, i])
        for name in CATEGORIES
        if present[CATEGORY_ID[name]]
    }
    for summary, names in SUMMARIES.items():
        cols = [CATEGORY_ID[n] for n in names if present[CATEGORY_ID[n]]]
        if cols:
            stats[f"mean_iou_{summary}"] = lambda idx, cols=cols: np.nanmean(
                _iou(resampled_sums(per_house, idx))[:, cols], axis=1
            )
    return stats


def _interval(stat: Callable, houses: int) -> list[float | None]:
    """[value, lo, hi] of a statistic, the interval a cluster bootstrap over the houses."""
    d = resampled_difference(stat, houses)
    return [d["mean"], d["lo"], d["hi"]]


def _one(path: str, per_house: np.ndarray) -> dict:
    stats = _statistics(per_house)
    n = len(per_house)
    pooled = per_house.sum(0)
    return {
        "path": portable(path),
        "sha256": file_sha256(Path(path)),
        "pixel_accuracy": float(np.trace(pooled) / pooled.sum()),
        "pixels": {c: int(pooled[CATEGORY_ID[c]].sum()) for c in CATEGORIES if c in stats},
        "iou": {k: _interval(f, n) for k, f in stats.items()},
    }


def _paired(a: np.ndarray, b: np.ndarray) -> dict:
    """a − b of every statistic both hold, the same resampled houses on both sides."""
    sa, sb = _statistics(a), _statistics(b)
    return {
        k: resampled_difference(lambda idx, k=k: sa[k](idx) - sb[k](idx), len(a))
        for k in sa
        if k in sb
    }


def run(cfg: SegEvalConfig) -> dict:
    """Label the frames with every segmenter; the JSON written to ``cfg.output`` (and the
    per-house confusions beside it)."""
    if not cfg.segmenters:
        raise ConfigError("segmenters= is empty: name at least one, e.g. segmenters={a: x.pt}")
    baseline = cfg.baseline or next(iter(cfg.segmenters))
    if baseline not in cfg.segmenters:
        raise ConfigError(
            f"baseline={baseline!r} is not one of segmenters ({', '.join(cfg.segmenters)})"
        )
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    rgb, sem, houses, windows = read_frames(cfg.data, cfg.frames, cfg.seed)
    cms = {}
    for name, path in cfg.segmenters.items():
        model = load_segmenter(path).for_inference()
        cms[name] = house_confusions(model.labels, rgb, sem, houses, cfg.batch_size)
    result = {
        "data": portable(cfg.data),
        "windows": int(len(windows)),
        "frames": int(len(rgb)),
        "houses": int(len(np.unique(houses))),
        "seed": cfg.seed,
        "summaries": SUMMARIES,
        "baseline": baseline,
        "segmenters": {n: _one(p, cms[n]) for n, p in cfg.segmenters.items()},
        "minus_baseline": {n: _paired(cms[n], cms[baseline]) for n in cms if n != baseline},
    }
    out = Path(cfg.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        out.with_name(out.stem + "_confusion.npz"),
        house=np.unique(houses),
        window=windows,
        **{f"cm_{n}": c for n, c in cms.items()},
    )
    write_json(out, result)
    return result
