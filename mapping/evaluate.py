"""Evaluating a trained ensemble on map data: the thesis's table 4.2 metrics (occupancy and
semantics, per class and mean, under L2M's definition — the table's — and mjnav's), F1 on cells
the agent has not observed against simply copying the projection, and whether the ensemble's
variance predicts its errors (AUROC). Beside ``eval.json`` it keeps each window's confusion
matrices and house (``eval_confusion.npz``), so two ensembles evaluated on the same windows can
be compared by a paired bootstrap over houses."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import DataLoader
from tqdm import tqdm

from mapping.checkpoint import CheckpointError
from mapping.dataset import MapWindows, input_cache
from mapping.metrics import (
    class_metrics,
    confusion_per_window,
    l2m_metrics,
    sigma_histograms,
    sum_by_group,
)
from mapping.models import Ensemble, inference_precision
from mapping.projection import UNKNOWN
from mapping.train import load_member, segmenter_for
from mjnav.files import portable, write_json


@dataclass
class EvalConfig:
    """Schema of ``conf/eval_mapper.yaml``."""

    checkpoints: str = "outputs/mapper"  # a folder of member*.pt
    data: str = "outputs/map_data/val.h5"
    batch_size: int = 8
    max_windows: int = 0
    segmentation: str = "gt"  # gt or learned (with ``segmenter``)
    segmenter: str = "outputs/segmenter/segmenter.pt"
    cache: bool = True  # reuse (or build) the projected inputs beside the data file
    output: str = ""  # empty: <checkpoints>/eval.json
    precision: str = "fp32"  # fp32 or bf16 inference (mapping.models.inference_precision)
    progress: bool = True  # a tqdm bar over the batches (on stderr)
    history: bool = True  # accumulate a file's stored history (mapping.train.TrainConfig.history)


def load_ensemble(folder: str | Path, expect_model: dict | None = None) -> Ensemble:
    """The ensemble of ``folder`` (member*.pt), ready for inference. Refuses members whose
    stored model configs differ from each other or from ``expect_model`` (the keys given),
    naming the file and the field."""
    paths = sorted(Path(folder).glob("member*.pt"))
    if not paths:
        raise FileNotFoundError(f"no member*.pt in {folder}; train with tools/train_mapper.py")
    members, first = [], None
    for p in paths:
        member = load_member(p)
        stored = member.stored_config.get("model", {})
        want = expect_model or first or {}
        diff = {k: (stored.get(k), v) for k, v in want.items() if stored.get(k) != v}
        if diff:
            raise CheckpointError(
                f"{p} does not match the model config: "
                + ", ".join(f"{k} is {a}, expected {b}" for k, (a, b) in diff.items())
            )
        first = first or stored
        members.append(member)
    ens = Ensemble(n=0)
    ens.members = torch.nn.ModuleList(members)
    return ens.for_inference()


def auroc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of ``scores`` for the ``positive`` labels (rank formula)."""
    pos, neg = positive.sum(), (~positive).sum()
    if pos == 0 or neg == 0:
        return float("nan")
    ranks = np.empty(len(scores))
    order = np.argsort(scores, kind="mergesort")
    ranks[order] = np.arange(1, len(scores) + 1)
    # ties: average ranks
    sorted_scores = scores[order]
    _, start, counts = np.unique(sorted_scores, return_index=True, return_counts=True)
    for s, c in zip(start, counts, strict=True):
        if c > 1:
            ranks[order[s : s + c]] = s + (c + 1) / 2
    return float((ranks[positive].sum() - pos * (pos + 1) / 2) / (pos * neg))


def _accumulate(acc: dict, out: dict, batch: dict, n_cls: int) -> None:
    """One batch's per-window confusions and per-cell uncertainty into ``acc``'s lists."""
    occ_p, sem_p = out["occupancy"].argmax(2).numpy(), out["semantic"].argmax(2).numpy()
    occ_t, sem_t = batch["occupancy_target"].numpy(), batch["semantic_target"].numpy()
    unobserved = (batch["spatial"][:, :, UNKNOWN] > 0.5).numpy()
    copied = batch["semantic"].argmax(2).numpy()  # copying the projection: its top class
    acc["occupancy"].append(confusion_per_window(occ_p, occ_t, 3))
    acc["semantic"].append(confusion_per_window(sem_p, sem_t, n_cls))
    # occupancy: copying the projection (all cells), and the ensemble on unobserved cells
    acc["occupancy_copy"].append(confusion_per_window(batch["spatial"].argmax(2).numpy(), occ_t, 3))
    acc["occupancy_unobserved"].append(confusion_per_window(occ_p, occ_t, 3, unobserved))
    acc["semantic_unobserved"].append(confusion_per_window(sem_p, sem_t, n_cls, unobserved))
    acc["copy_unobserved"].append(confusion_per_window(copied, sem_t, n_cls, unobserved))
    var = out["semantic_var"].gather(2, torch.from_numpy(sem_p).unsqueeze(2)).squeeze(2).numpy()
    sd = np.sqrt(var)
    acc["sigma"].append(sd.ravel())
    # σ's histograms on right / wrong cells, per window (paired AUROC intervals)
    acc["hists"].append(sigma_histograms(sd, sem_p != sem_t))
    acc["sigma_all"].append(out["semantic_var"].sum(2).sqrt().numpy().ravel())
    acc["confidence"].append(out["semantic"].amax(2).numpy().ravel())
    acc["wrong"].append((sem_p != sem_t).ravel())
    acc["unobs"].append(unobserved.ravel())


CONFUSIONS = (  # per window (W, C, C), saved in <eval>_confusion.npz under these names
    "occupancy",
    "occupancy_copy",
    "occupancy_unobserved",
    "semantic",
    "semantic_unobserved",
    "copy_unobserved",
)


def _aurocs(c: dict) -> dict:
    """σ's AUROC for the mean prediction's errors, and its references."""
    wrong, u = c["wrong"], c["unobs"]
    return {
        "uncertainty_auroc": auroc(c["sigma"], wrong),
        # the spread over all classes, not only the predicted one's
        "uncertainty_auroc_all_classes": auroc(c["sigma_all"], wrong),
        "uncertainty_auroc_unobserved": auroc(c["sigma"][u], wrong[u]),
        # a reference, not σ: the mean prediction's own doubt (1 − its top probability) also
        # counts what every member finds ambiguous, which the members' disagreement σ cannot see
        "uncertainty_auroc_max_probability": auroc(1.0 - c["confidence"], wrong),
    }


def _eval_windows(cfg: EvalConfig) -> MapWindows:
    """The windows to evaluate on (the first ``max_windows`` when set), from the cache if kept."""
    seg = segmenter_for(cfg.segmentation, cfg.segmenter)
    cache = input_cache(cfg.data, seg, history=cfg.history) if cfg.cache else None
    data = MapWindows(cfg.data, segmenter=seg, cache=cache, history=cfg.history)
    if cfg.max_windows:
        data.indices = data.indices[: cfg.max_windows]
    return data


def _predict(ens: Ensemble, data: MapWindows, cfg: EvalConfig) -> dict:
    """The ensemble's per-window confusions and per-cell figures over ``data``, concatenated."""
    n_cls = ens.members[0].num_classes
    acc = {
        k: [] for k in (*CONFUSIONS, "sigma", "sigma_all", "confidence", "wrong", "unobs", "hists")
    }
    loader = DataLoader(data, batch_size=cfg.batch_size)
    for batch in tqdm(loader, desc="evaluating", unit="batch", disable=not cfg.progress):
        with inference_precision(cfg.precision):
            out = ens.predict(batch["spatial"], batch["semantic"])
        _accumulate(acc, out, batch, n_cls)
    return {k: np.concatenate(v) for k, v in acc.items()}


def _save_confusions(out_path: Path, c: dict, houses: np.ndarray, data: MapWindows) -> None:
    """The per-window confusions, houses and per-house σ histograms beside ``out_path``."""
    np.savez_compressed(
        out_path.with_name(out_path.stem + "_confusion.npz"),
        **{k: c[k] for k in CONFUSIONS},
        # σ's histograms summed per house (what the paired bootstrap over houses resamples)
        sigma_hist=sum_by_group(c["hists"], houses).astype(np.uint64),
        sigma_hist_house=np.unique(houses),
        house=houses,
        window=np.asarray(data.indices),
    )


def run(cfg: EvalConfig) -> dict:
    """Evaluate the ensemble of ``cfg.checkpoints``: eval.json and its confusions; the metrics."""
    ens = load_ensemble(cfg.checkpoints)
    data = _eval_windows(cfg)
    c = _predict(ens, data, cfg)
    cm_o, cm_s = c["occupancy"].sum(0), c["semantic"].sum(0)
    houses = window_houses(cfg.data, data.indices)
    result = {
        "checkpoints": str(cfg.checkpoints),
        "members": len(ens.members),  # (σ needs two or more: one member's σ is 0 everywhere)
        "data": str(cfg.data),
        "segmentation": cfg.segmentation,
        "history": bool(cfg.history and data.has_history),  # inputs counting stored history
        "windows": len(data),
        "houses": int(len(np.unique(houses))),
        "occupancy": class_metrics(cm_o) | {"l2m": l2m_metrics(cm_o)},
        "semantic": class_metrics(cm_s) | {"l2m": l2m_metrics(cm_s)},
        # what the projection alone gives (an observed cell keeps its class, the rest stay
        # unknown), and the ensemble's occupancy on the cells the window has not observed
        "occupancy_copy_projection": class_metrics(c["occupancy_copy"].sum(0))
        | {"l2m": l2m_metrics(c["occupancy_copy"].sum(0))},
        "occupancy_unobserved": class_metrics(c["occupancy_unobserved"].sum(0)),
        "unobserved_semantic_f1": {
            "ensemble": class_metrics(c["semantic_unobserved"].sum(0))["mean"]["f1"],
            "copy_projection": class_metrics(c["copy_unobserved"].sum(0))["mean"]["f1"],
        },
    } | _aurocs(c)
    out_path = Path(cfg.output) if cfg.output else Path(cfg.checkpoints) / "eval.json"
    out_path.parent.mkdir(parents=True, exist_ok=True)
    _save_confusions(out_path, c, houses, data)
    write_json(out_path, portable(result))  # (paths relative to the repository)
    return result


def window_houses(data: str | Path, indices: np.ndarray) -> np.ndarray:
    """The house each window of a map-data file came from (``mjnav.datagen`` stores windows
    house by house, ``windows_per_house`` each); each window its own unit when the file's
    attributes do not add up to that."""
    indices = np.asarray(indices)
    with h5py.File(data, "r") as f:
        attrs, total = dict(f.attrs), f["depth"].shape[0]
    try:
        per = int(json.loads(attrs["config"])["windows_per_house"])
        houses = len(json.loads(attrs["scenes_done"]))
    except (KeyError, TypeError, ValueError):
        return indices
    return indices // per if per > 0 and per * houses == total else indices
