"""Calibrating the own stop on map windows (``tools/calibrate_stop.py``).

Each window of a map-data file (``mjnav.datagen``: 10 steps of depth, labels, RGB, poses and the
ground-truth crops) is run through the agent's own online pipeline — the segmenter (or the
simulator's labels), the ensemble, the global-map fusion and the observation counts
(:class:`~mapping.online.OnlineMapper`) — and at its last step the stop statistics
(:func:`~policy.agent.stop_statistics`) are taken for every target class: the observed points of
the class within ``distance_m`` of the agent, their share, the best μ. A (window, class) pair is
positive when the ground truth has a cell of the class within the success distance of the agent.
Precision and recall of the evidence rule over a grid of thresholds, and of the thesis's rule (μ ≥
its threshold within reach), say which thresholds to use.

The chosen thresholds are stored beside the segmenter's weights (``<segmenter>.stop.json``;
:data:`GT_CALIBRATION` for the simulator's labels) and read by :func:`stop_for`, so an agent
takes the thresholds calibrated for the labels it sees unless it is given its own.

Reach is a straight-line disc here (the agent measures it around obstacles), and a window holds
10 steps of observations where an episode accumulates all of its steps: the counts an agent sees
are at least these.
"""

from __future__ import annotations

import itertools
import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import h5py
import numpy as np
import torch
from tqdm import tqdm

from mapping.online import OnlineMapper
from mapping.projection import ProjectionConfig
from mjnav.categories import CATEGORY_ID, TARGET_CATEGORIES
from mjnav.files import portable, write_json
from mjnav.geometry import BODY
from policy.agent import THRESHOLDS, PolicyConfigError, StopConfig, stop_statistics

# the stop thresholds for the simulator's labels (segmentation=gt), which have no weights file
GT_CALIBRATION = "weights/gt_labels.stop.json"


@dataclass
class CalibrationConfig:
    """Schema of ``conf/calibrate_stop.yaml``."""

    data: str = "outputs/map_data/val.h5"  # map windows of val houses, collected with rgb=true
    checkpoints: str = "weights/l2m_baseline_paths"
    segmentation: str = "learned"  # learned (the segmenter on RGB) or gt (simulator labels)
    segmenter: str = "weights/segmenter_paths_more.pt"  # the evaluation's default
    # pixels the segmenter is less sure of are void (the evaluation's segmenter_min_confidence;
    # a calibration is for one value: it is stored as <segmenter>.conf<value>.stop.json)
    segmenter_min_confidence: float = 0.0
    max_windows: int = 0  # 0: all
    batch: int = 16
    distance_m: float = 0.9  # the rule's reach (agent.stop.distance_m)
    success_m: float = BODY.success_distance_m  # a class this close in the ground truth: positive
    thesis_threshold: float = 0.75
    min_points: list[int] = field(default_factory=lambda: [1, 10, 20, 50, 100, 200, 400, 800, 1600])
    min_share: list[float] = field(default_factory=lambda: [0.0, 0.05, 0.1, 0.2, 0.3, 0.5])
    min_mu: list[float] = field(default_factory=lambda: [0.0, 0.05, 0.1, 0.2, 0.3, 0.5])
    beta: float = 0.5  # thresholds are chosen by F_beta (< 1: precision weighs more) ...
    # ... or, when > 0, the highest recall with at least this precision (an agent checks the rule
    # at every step, so a looser rule than the windows' best F_beta stops wrongly in episodes);
    # of rules with the same precision and recall, the one asking the most evidence
    min_precision: float = 0.0
    write: bool = False  # store the chosen thresholds beside the segmenter (stop_for reads them)
    output: str = "outputs/stop_calibration"
    progress: bool = True


def _disc(shape: tuple[int, int], centre: np.ndarray, radius_cells: float) -> np.ndarray:
    rr, cc = np.indices(shape)
    return (rr + 0.5 - centre[0]) ** 2 + (cc + 0.5 - centre[1]) ** 2 <= radius_cells**2


def window_statistics(
    f: h5py.File,
    rows: slice,
    mapper_for,
    labels_of,
    cfg: CalibrationConfig,
    cats: list[int],
) -> tuple[np.ndarray, np.ndarray]:
    """(windows × len(cats), 3) stop statistics (points, share, best μ) at the last steps of
    the windows ``rows``, and whether each class is truly within ``success_m`` (bool, same
    rows)."""
    cell = float(f.attrs["crop_cell_m"])
    size = int(f.attrs["crop_size"])
    stats, truth = [], []
    poses = f["pose"][rows]
    b = len(poses)
    mapper = mapper_for(b)
    depth = f["depth"][rows].astype(np.float32)
    labels = labels_of(f, rows)
    gt = f["gt_semantic"][rows]
    half = 4.0  # m around the window's last pose: room for every point the window sees
    n = int(2 * half / cell)
    for i in range(b):
        origin = poses[i, -1, :2] - half
        mapper.reset(i, tuple(float(v) for v in origin), (n, n))
    for t in range(depth.shape[1]):
        mapper.step(list(range(b)), depth[:, t], labels[:, t], poses[:, t])
    r = cfg.distance_m / cell
    for i in range(b):
        mu = mapper.maps[i].semantic[0].numpy()
        counts = mapper.counts[i].label_counts(recent=True).numpy()
        reach = _disc((n, n), np.array([half / cell, half / cell]), r)  # the agent: the middle
        stats.append(np.stack(stop_statistics(counts, mu, reach, cats), 1))
        # the ground-truth crop at the last step: agent at the centre
        crop_centre = np.array([size / 2, size / 2])
        near = _disc((size, size), crop_centre, cfg.success_m / cell)
        truth.append([bool((gt[i, -1][near] == c).any()) for c in cats])
    return np.concatenate(stats), np.asarray(truth).reshape(-1)


def pr(pred: np.ndarray, truth: np.ndarray, beta: float) -> dict:
    tp = int((pred & truth).sum())
    fp = int((pred & ~truth).sum())
    fn = int((~pred & truth).sum())
    p = tp / (tp + fp) if tp + fp else 0.0
    r = tp / (tp + fn) if tp + fn else 0.0
    b2 = beta**2
    f = (1 + b2) * p * r / (b2 * p + r) if p + r else 0.0
    return {"precision": p, "recall": r, "f_beta": f, "fires": tp + fp, "tp": tp}


def calibrate(stats: np.ndarray, truth: np.ndarray, cfg: CalibrationConfig) -> dict:
    """Precision / recall of every threshold combination and of the thesis's rule."""
    points, share, mu = stats[:, 0], stats[:, 1], stats[:, 2]
    grid = []
    for p, s, m in itertools.product(cfg.min_points, cfg.min_share, cfg.min_mu):
        rule = StopConfig(min_points=p, min_share=s, min_mu=m)
        grid.append(
            {"min_points": p, "min_share": s, "min_mu": m}
            | pr(rule.passes(points, share, mu), truth, cfg.beta)
        )
    best = max(grid, key=lambda g: (g["f_beta"], g["precision"]))
    chosen = best
    if cfg.min_precision > 0:
        precise = [g for g in grid if g["precision"] >= cfg.min_precision and g["tp"]]
        if not precise:
            raise PolicyConfigError(
                f"no threshold of the grid reaches precision {cfg.min_precision} on these "
                "windows: lower min_precision or widen the grid (min_points, min_share)"
            )
        # ties (the same windows fire): the rule asking the most evidence, which the agent's
        # many more checks per episode than the windows' one pass least often by chance
        chosen = max(
            precise, key=lambda g: tuple(g[k] for k in ("recall", "precision", *THRESHOLDS))
        )
    thesis = pr(mu >= cfg.thesis_threshold, truth, cfg.beta)
    return {
        "pairs": len(truth),
        "positives": int(truth.sum()),
        "best": best,
        "chosen": chosen,
        "chosen_by": (
            f"highest recall at precision >= {cfg.min_precision}"
            if cfg.min_precision > 0
            else f"best F{cfg.beta:g}"
        ),
        "thesis_rule": {"threshold": cfg.thesis_threshold} | thesis,
        "grid": grid,
    }


def run(cfg: CalibrationConfig, ensemble, segmenter) -> dict:
    """Statistics of every window (in batches), then :func:`calibrate`."""
    cats = [CATEGORY_ID[c] for c in TARGET_CATEGORIES]
    with h5py.File(cfg.data, "r") as f:
        n = f["depth"].shape[0]
        n = min(n, cfg.max_windows) if cfg.max_windows else n
        K = np.asarray(f.attrs["K"])
        proj = ProjectionConfig(
            size=int(f.attrs["crop_size"]),
            cell_m=float(f.attrs["crop_cell_m"]),
            camera_height_m=float(f.attrs["camera_height_m"]),
        )

        def mapper_for(b):
            return OnlineMapper(b, K, proj, ensemble, window=int(f.attrs["window"]))

        def labels_of(f, idx):
            if segmenter is None:
                return f["semantic"][idx].astype(np.int64)
            rgb = torch.as_tensor(f["rgb"][idx])
            b, t = rgb.shape[:2]
            with torch.no_grad():
                lab = segmenter.labels(rgb.flatten(0, 1))
            return lab.view(b, t, *lab.shape[1:]).numpy()

        all_stats, all_truth = [], []
        batches = range(0, n, cfg.batch)
        for lo in tqdm(batches, desc="windows", disable=not cfg.progress, unit="batch"):
            rows = slice(lo, min(lo + cfg.batch, n))
            s, t = window_statistics(f, rows, mapper_for, labels_of, cfg, cats)
            all_stats.append(s)
            all_truth.append(t)
    stats, truth = np.concatenate(all_stats), np.concatenate(all_truth)
    out = calibrate(stats, truth, cfg)
    out["windows"] = n
    out["classes"] = list(TARGET_CATEGORIES)
    return out | {"_stats": stats, "_truth": truth}


def calibrate_and_write(cfg: CalibrationConfig, command: str = "") -> dict:
    """tools/calibrate_stop.py: the statistics of ``cfg.data``'s windows with the configured
    ensemble and segmenter, the calibration (written beside the segmenter with
    ``cfg.write``), and under ``cfg.output``: statistics.npz, calibration.json and the
    precision-recall plot. ``command``: how it was run, for the written calibration."""
    from mapping.evaluate import load_ensemble
    from mapping.train import segmenter_for

    torch.set_num_threads(max(1, torch.get_num_threads()))
    segmenter = segmenter_for(cfg.segmentation, cfg.segmenter, cfg.segmenter_min_confidence)
    out = run(cfg, load_ensemble(cfg.checkpoints), segmenter)
    stats, truth = out.pop("_stats"), out.pop("_truth")
    folder = Path(cfg.output)
    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(folder / "statistics.npz", stats=stats, truth=truth)
    if cfg.write:
        provenance = {k: out[k] for k in ("chosen_by", "windows", "pairs", "positives")}
        provenance |= {"date": time.strftime("%Y-%m-%d"), "command": command}
        provenance |= {
            k: getattr(cfg, k)
            for k in (
                "data",
                "checkpoints",
                "segmentation",
                "segmenter",
                "segmenter_min_confidence",
            )
        }
        path = calibration_path(cfg.segmentation, cfg.segmenter, cfg.segmenter_min_confidence)
        out["written"] = str(write_calibration(path, out["chosen"], provenance))
    write_json(folder / "calibration.json", portable(out | {"config": vars(cfg)}))
    _plot(out, folder / "precision_recall.png")
    return out


def _plot(out: dict, path: Path) -> None:
    """The evidence rule's grid in precision-recall, the chosen thresholds and the thesis's rule."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    g = out["grid"]
    recall, precision = [x["recall"] for x in g], [x["precision"] for x in g]
    ax.scatter(recall, precision, s=6, alpha=0.5, label="evidence rule grid")
    b, t = out["chosen"], out["thesis_rule"]
    ax.scatter([b["recall"]], [b["precision"]], c="r", label=f"chosen ({out['chosen_by']})")
    ax.scatter([t["recall"]], [t["precision"]], c="k", marker="x", label="thesis μ ≥ 0.75")
    ax.set(xlabel="recall", ylabel="precision", title=f"own stop on {out['windows']} val windows")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def calibration_path(segmentation: str, segmenter: str | Path, min_confidence: float = 0.0) -> Path:
    """Where the stop thresholds for a source of labels live: ``<segmenter>.stop.json`` beside a
    segmenter's weights (``segmentation=learned``; ``<segmenter>.conf<min_confidence>.stop.json``
    for its labels left void below a confidence), :data:`GT_CALIBRATION` for the simulator's."""
    if segmentation == "gt":
        return Path(GT_CALIBRATION)
    p = Path(segmenter)
    conf = f".conf{min_confidence:g}" if min_confidence else ""
    return p.with_name(p.name.removesuffix(".pt") + conf + ".stop.json")


def write_calibration(path: str | Path, chosen: dict, provenance: dict) -> Path:
    """The chosen thresholds (with their precision / recall and where they come from) into
    ``path``, written whole or not at all."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {k: chosen[k] for k in (*THRESHOLDS, "persist") if k in chosen}
    blob |= {k: chosen[k] for k in ("precision", "recall", "tp", "fires") if k in chosen}
    return write_json(path, blob | {"provenance": provenance}, default=str)


def read_calibration(path: str | Path) -> dict:
    """The thresholds of a calibration file (and its ``persist``, 1 where it has none: window
    calibrations); a clear error for a missing or broken one."""
    path = Path(path)
    try:
        blob = json.loads(path.read_text())
        values = {k: blob[k] for k in THRESHOLDS}
        persist = int(blob.get("persist", 1))
    except FileNotFoundError:
        raise
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise PolicyConfigError(
            f"{path}: not a stop calibration ({e!r}); it needs {', '.join(THRESHOLDS)} — "
            "rewrite it with tools/calibrate_stop.py write=true"
        ) from None
    return {"min_points": int(values["min_points"]), "persist": persist} | {
        k: float(values[k]) for k in ("min_share", "min_mu")
    }


def stop_for(
    stop: StopConfig,
    segmentation: str,
    segmenter: str | Path,
    path: str | Path = "",
    min_confidence: float = 0.0,
) -> tuple[StopConfig, Path | None]:
    """``stop`` with the evidence thresholds it leaves unset taken from the calibration for the
    agent's labels (``path``, or :func:`calibration_path`), and the file they came from (None
    when nothing was unset). Thresholds the caller set are kept; ``persist`` left unset comes
    from the file where one is read (else the agent takes 1)."""
    unset = stop.unset()
    if not unset:
        return stop, None
    path = Path(path) if path else calibration_path(segmentation, segmenter, min_confidence)
    try:
        values = read_calibration(path)
    except FileNotFoundError:
        source = "segmentation=gt" if segmentation == "gt" else f"segmenter={segmenter}"
        if min_confidence and segmentation != "gt":
            source += f" segmenter_min_confidence={min_confidence:g}"
        raise PolicyConfigError(
            f"agent.stop.{', '.join(unset)} are unset and the stop calibration {path} does not "
            f"exist: calibrate the own stop for {source} with `python tools/calibrate_stop.py "
            f"data=<val map windows{'' if segmentation == 'gt' else ', rgb=true'}> {source} "
            "min_precision=0.8 write=true`, or set agent.stop.min_points / min_share / min_mu"
        ) from None
    if stop.persist is None:
        unset = [*unset, "persist"]
    return replace(stop, **{k: values[k] for k in unset}), path
