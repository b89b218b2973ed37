"""Two ensembles evaluated on the same map windows (``mapping.evaluate`` outputs), compared
window by window: each metric under L2M's and mjnav's definitions with the paired difference
a − b and its 95 % cluster-bootstrap interval over houses, per-class F1, the AUROCs and σ's
binned AUROC with its paired difference (``tools/compare_maps.py`` prints it as JSON)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mapping.metrics import grouped_auroc, grouped_metric, l2m_metrics
from mjnav.errors import ConfigError
from mjnav.stats import resampled_difference

AUROCS = (
    "uncertainty_auroc",
    "uncertainty_auroc_all_classes",
    "uncertainty_auroc_unobserved",
)


@dataclass
class CompareMapsConfig:
    a: str = ""  # an eval_mapper output (eval.json; its _confusion.npz beside it)
    b: str = ""
    # the two data files hold the same windows (one collected again with history=true: the
    # same paths and ground truth, other inputs): accept two files whose windows and houses
    # match; false (default): both must be one file
    same_windows: bool = False


def _load(path: str) -> tuple[dict, dict]:
    p = Path(path)
    npz = p.with_name(p.stem + "_confusion.npz")
    if not p.exists() or not npz.exists():
        raise ConfigError(
            f"{p} (and {npz.name} beside it) not found: write them with tools/eval_mapper.py "
            f"output={p}"
        )
    with np.load(npz) as z:
        return json.loads(p.read_text()), {k: z[k] for k in z.files}


def _same_file(a: str, b: str) -> bool:
    """Two data paths as recorded (relative or absolute, through links) name one file."""
    try:
        return a == b or Path(a).resolve().samefile(Path(b).resolve())
    except OSError:  # one of them is gone: only the names can tell
        return False


def compare(cfg: CompareMapsConfig) -> dict:
    (ja, ca), (jb, cb) = _load(cfg.a), _load(cfg.b)
    same = np.array_equal(ca["window"], cb["window"]) and np.array_equal(ca["house"], cb["house"])
    one_file = _same_file(ja["data"], jb["data"])
    if not same or not (cfg.same_windows or one_file):
        raise ConfigError(
            f"{cfg.a} and {cfg.b} were evaluated on different windows ({ja['data']}: "
            f"{len(ca['window'])}, {jb['data']}: {len(cb['window'])}); evaluate both on one file "
            "with the same max_windows (or, for a file collected again with history=true, "
            "same_windows=true)"
        )
    out: dict = {"a": cfg.a, "b": cfg.b, "data": ja["data"], "windows": int(len(ca["window"]))}
    if not one_file:
        out["data_b"] = jb["data"]
    out["houses"] = int(len(np.unique(ca["house"])))
    for head in ("occupancy", "semantic"):
        for definition in ("l2m", "mjnav"):
            for metric in ("accuracy", "iou", "f1"):
                fa = grouped_metric(ca[head], ca["house"], metric, definition)
                fb = grouped_metric(cb[head], cb["house"], metric, definition)
                whole = np.arange(fa.num_units)[None]
                d = resampled_difference(lambda idx, fa=fa, fb=fb: fa(idx) - fb(idx), fa.num_units)
                out[f"{head}_{metric}_{definition}"] = {
                    "a": float(fa(whole)[0]),
                    "b": float(fb(whole)[0]),
                    "a_minus_b": d,
                }
    out["per_class_f1"] = {
        "a": l2m_metrics(ca["semantic"].sum(0))["per_class_f1"],
        "b": l2m_metrics(cb["semantic"].sum(0))["per_class_f1"],
    }
    out["auroc"] = {k: {"a": ja.get(k), "b": jb.get(k)} for k in AUROCS}
    if (
        "sigma_hist_house" in ca and "sigma_hist_house" in cb
    ):  # σ's AUROC (binned), paired over houses
        fa, fb = (
            grouped_auroc(ca["sigma_hist"], ca["sigma_hist_house"]),
            grouped_auroc(cb["sigma_hist"], cb["sigma_hist_house"]),
        )
        whole = np.arange(fa.num_units)[None]
        out["auroc"]["uncertainty_auroc_binned"] = {
            "a": float(fa(whole)[0]),
            "b": float(fb(whole)[0]),
            "a_minus_b": resampled_difference(lambda idx: fa(idx) - fb(idx), fa.num_units),
        }
    return out
