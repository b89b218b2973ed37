"""Map metrics from confusion matrices (thesis table 4.2), under two definitions, each naming
the classes it averages over.

- **L2M's** (the one thesis table 4.2 reports; L2M's public ``SemMapTester`` in ``tester.py``
  with its ``metrics.py``): one confusion matrix over all cells and windows; per class
  Acc = TP / (truth + ε), IoU = TP / (truth + predicted − TP + ε), F1 = 2 TP / (truth +
  predicted + ε), so a class absent from truth and prediction scores 0, not NaN. Occupancy:
  Acc is the *overall* pixel accuracy, IoU and F1 the mean over its 3 classes. Semantics: the
  means of Acc, IoU and F1 over the fixed 9 classes of ``L2M_SEMANTIC_CLASSES``.
- **mjnav's**: the mean of per-class recall ("accuracy"), IoU and F1 over every class present
  in the ground truth (all 27 may count).
"""

from __future__ import annotations

import numpy as np

from mjnav.categories import CATEGORIES, CATEGORY_ID

EPS = 1e-10  # L2M's
# L2M's SemMapTester.object_classes (its 'floor' and 'wall' are our free-space and structure)
L2M_SEMANTIC_CLASSES = (
    "void",
    "chair",
    "table",
    "cushion",
    "sofa",
    "bed",
    "counter",
    "structure",
    "free-space",
)
OCCUPANCY_CLASSES = ("unknown", "occupied", "free")


def confusion(
    pred: np.ndarray, target: np.ndarray, num_classes: int, mask: np.ndarray | None = None
) -> np.ndarray:
    """(C, C) counts, rows = truth, columns = prediction, over the cells of ``mask``."""
    p, t = pred.ravel(), target.ravel()
    if mask is not None:
        keep = mask.ravel().astype(bool)
        p, t = p[keep], t[keep]
    return np.bincount(t * num_classes + p, minlength=num_classes * num_classes).reshape(
        num_classes, num_classes
    )


def confusion_per_window(
    pred: np.ndarray, target: np.ndarray, num_classes: int, mask: np.ndarray | None = None
) -> np.ndarray:
    """(B, C, C) counts per window of (B, …) label arrays, rows = truth; with ``mask`` (like
    ``target``) only the cells where it is true count."""
    if mask is not None:  # the other cells go to an extra truth class, dropped after
        full = confusion_per_window(pred, np.where(mask, target, num_classes), num_classes + 1)
        return full[:, :num_classes, :num_classes]
    b = pred.shape[0]
    flat = (
        np.arange(b)[:, None] * num_classes**2
        + target.reshape(b, -1).astype(np.int64) * num_classes
        + pred.reshape(b, -1)
    )
    return np.bincount(flat.ravel(), minlength=b * num_classes**2).reshape(
        b, num_classes, num_classes
    )


def per_class(cm: np.ndarray, eps: float = 0.0) -> dict[str, np.ndarray]:
    """Per-class accuracy (recall), IoU and F1 of a (…, C, C) confusion (rows = truth), each
    (…, C); with ``eps`` 0 a class absent from truth and prediction is NaN (L2M's ε: 0)."""
    tp = np.diagonal(cm, axis1=-2, axis2=-1).astype(float)
    truth, predicted = cm.sum(-1).astype(float), cm.sum(-2).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "accuracy": tp / (truth + eps),
            "iou": tp / (truth + predicted - tp + eps),
            "f1": 2 * tp / (truth + predicted + eps),
        }


def class_metrics(cm: np.ndarray) -> dict:
    """mjnav's definition: per-class accuracy (recall), IoU and F1, and their means over the
    classes present in the ground truth (listed in ``mean_classes``)."""
    truth = cm.sum(1)
    present = truth > 0
    per = per_class(cm, 0.0)
    means = {
        k: float(np.nanmean(v[present])) if present.any() else float("nan") for k, v in per.items()
    }
    names = {len(CATEGORIES): CATEGORIES, len(OCCUPANCY_CLASSES): OCCUPANCY_CLASSES}.get(
        len(cm), [str(i) for i in range(len(cm))]
    )
    return {
        "per_class": {
            k: [None if not present[i] else float(v[i]) for i in range(len(v))]
            for k, v in per.items()
        },
        "mean": means,
        "mean_classes": [names[i] for i in np.flatnonzero(present)],
        "overall_accuracy": float(np.diag(cm).sum() / max(cm.sum(), 1)),
    }


def l2m_metrics(cm: np.ndarray) -> dict:
    """L2M's definition (see the module docstring) for a (3, 3) occupancy or a (27, 27)
    semantic confusion matrix: means of accuracy, IoU and F1 with the classes they cover."""
    per = per_class(cm, EPS)
    if len(cm) == len(OCCUPANCY_CLASSES):
        return {
            "accuracy": float(np.diag(cm).sum() / (cm.sum() + EPS)),
            "accuracy_kind": "overall pixel accuracy",
            "iou": float(np.nanmean(per["iou"])),
            "f1": float(np.nanmean(per["f1"])),
            "classes": list(OCCUPANCY_CLASSES),
        }
    idx = [CATEGORY_ID[c] for c in L2M_SEMANTIC_CLASSES]
    return {
        "accuracy": float(per["accuracy"][idx].mean()),
        "accuracy_kind": "mean per-class accuracy",
        "iou": float(per["iou"][idx].mean()),
        "f1": float(per["f1"][idx].mean()),
        "classes": list(L2M_SEMANTIC_CLASSES),
        "per_class_f1": {
            c: float(per["f1"][i]) for c, i in zip(L2M_SEMANTIC_CLASSES, idx, strict=True)
        },
    }


def sum_by_group(rows: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """``rows`` (W, …) summed per value of ``groups`` (W,), in ``np.unique`` order (float64)."""
    _, g = np.unique(groups, return_inverse=True)
    out = np.zeros((g.max() + 1, *rows.shape[1:]), dtype=np.float64)
    np.add.at(out, g, rows)
    return out


def resampled_sums(per_group: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Per row of resampled unit indices (…, G), the sum of those units' ``per_group`` entries."""
    rows = np.atleast_2d(idx)
    weights = np.stack([np.bincount(r, minlength=len(per_group)) for r in rows])
    return np.tensordot(weights, per_group, axes=1)


def grouped_metric(
    cms: np.ndarray, groups: np.ndarray, metric: str = "f1", definition: str = "l2m"
):
    """A statistic for a cluster bootstrap: ``cms`` (W, C, C) per window, ``groups`` (W,) the
    unit each window belongs to (its house). Returns ``f(idx)`` that maps rows of resampled unit
    indices (…, G) to ``metric`` ("accuracy", "iou" or "f1") of the pooled confusion matrix per
    row, under L2M's definition or mjnav's (``definition="mjnav"``)."""
    per_group = sum_by_group(cms, groups)

    def statistic(idx: np.ndarray) -> np.ndarray:
        return _batched_metric(resampled_sums(per_group, idx), metric, definition)

    statistic.num_units = len(per_group)
    return statistic


SIGMA_BINS = np.linspace(0.0, 0.5, 513)  # σ of a probability is at most 0.5


def sigma_histograms(sigma: np.ndarray, wrong: np.ndarray) -> np.ndarray:
    """Per window, the counts of its cells' σ in ``SIGMA_BINS``, for the correctly (row 0) and
    wrongly (row 1) classified cells: (W, 2, bins) from ``sigma`` / ``wrong`` (W, …). Summed
    over any set of windows (a house) they give that set's AUROC (:func:`binned_auroc`), which
    a cluster bootstrap over houses needs (a pooled AUROC is not a sum of per-window ones)."""
    w = len(sigma)
    b = np.clip(
        np.searchsorted(SIGMA_BINS, sigma.reshape(w, -1), side="right") - 1, 0, len(SIGMA_BINS) - 2
    )
    key = (np.arange(w)[:, None] * 2 + wrong.reshape(w, -1)) * (len(SIGMA_BINS) - 1) + b
    counts = np.bincount(key.ravel(), minlength=w * 2 * (len(SIGMA_BINS) - 1))
    return counts.reshape(w, 2, -1).astype(np.uint32)


def binned_auroc(hist: np.ndarray) -> np.ndarray:
    """AUROC of σ for errors from (…, 2, bins) histograms (right, wrong): the probability that a
    wrong cell's σ exceeds a right one's, cells in one bin counting half (ties)."""
    right, wrong = hist[..., 0, :].astype(np.float64), hist[..., 1, :].astype(np.float64)
    below = np.cumsum(right, -1) - right  # right cells in lower bins
    n_r, n_w = right.sum(-1), wrong.sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return ((wrong * (below + 0.5 * right)).sum(-1)) / (n_r * n_w)


def grouped_auroc(hists: np.ndarray, groups: np.ndarray):
    """As :func:`grouped_metric`, for σ's binned AUROC from ``sigma_histograms`` (per window or
    already per unit; ``groups`` names each row's unit)."""
    per_group = sum_by_group(hists, groups)

    def statistic(idx: np.ndarray) -> np.ndarray:
        return binned_auroc(resampled_sums(per_group, idx))

    statistic.num_units = len(per_group)
    return statistic


def _batched_metric(cm: np.ndarray, metric: str, definition: str) -> np.ndarray:
    """``metric`` of each of (B, C, C) confusion matrices, as ``l2m_metrics`` / ``class_metrics``."""
    if definition == "l2m" and c_is_occupancy(cm) and metric == "accuracy":
        return np.diagonal(cm, axis1=1, axis2=2).sum(1) / (cm.sum((1, 2)) + EPS)
    per = per_class(cm, EPS if definition == "l2m" else 0.0)[metric]
    truth = cm.sum(2)
    if definition == "l2m":
        cols = slice(None) if c_is_occupancy(cm) else [CATEGORY_ID[x] for x in L2M_SEMANTIC_CLASSES]
        return per[:, cols].mean(1)
    present = truth > 0
    return np.where(present, per, 0).sum(1) / np.maximum(present.sum(1), 1)


def c_is_occupancy(cm: np.ndarray) -> bool:
    return cm.shape[-1] == len(OCCUPANCY_CLASSES)
