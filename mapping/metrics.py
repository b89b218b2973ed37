"""Map metrics per class and their means (thesis table 4.2): accuracy, IoU, F1 over cells, on
the classes present in the ground truth."""

from __future__ import annotations

import numpy as np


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


def class_metrics(cm: np.ndarray) -> dict:
    """Per-class accuracy (recall), IoU and F1, and their means over the classes present."""
    tp = np.diag(cm).astype(float)
    truth, predicted = cm.sum(1).astype(float), cm.sum(0).astype(float)
    present = truth > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        acc = tp / truth
        iou = tp / (truth + predicted - tp)
        f1 = 2 * tp / (truth + predicted)
    per = {"accuracy": acc, "iou": iou, "f1": f1}
    means = {
        k: float(np.nanmean(v[present])) if present.any() else float("nan") for k, v in per.items()
    }
    return {
        "per_class": {
            k: [None if not present[i] else float(v[i]) for i in range(len(v))]
            for k, v in per.items()
        },
        "mean": means,
        "overall_accuracy": float(tp.sum() / max(cm.sum(), 1)),
    }
