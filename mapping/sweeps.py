"""Reading Hydra sweep runs of ``tools/train_mapper.py`` back: each job folder holds its
config.json and metrics.jsonl; settings are grouped and their last-epoch mean F1 (spatial and
object) averaged over seeds — the data of the thesis's figures 4.2–4.4."""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

SETTINGS = {
    "loss_weights": lambda c: (
        f"λs/λo={c['loss']['lambda_semantic'] / c['loss']['lambda_occupancy']:g}"
    ),
    "losses": lambda c: f"{c['loss']['occupancy']}/{c['loss']['semantic']}",
    "lstm": lambda c: "LSTM" if c["model"]["lstm"] else "no LSTM",
    "width": lambda c: f"width {c['model']['width']}",
}


def _natural(name: str) -> list:
    """Sort key: numbers in a setting's name compare as numbers (width 4 < 8 < 16)."""
    parts = re.split(r"(\d+(?:\.\d+)?)", name)  # text, number, text, …
    return [float(p) if i % 2 else p for i, p in enumerate(parts)]


def read_runs(sweep_dir: str | Path) -> list[dict]:
    """(config, last metrics record) of every finished job below ``sweep_dir``."""
    runs = []
    for cfg_path in sorted(Path(sweep_dir).glob("**/config.json")):
        metrics = cfg_path.parent / "metrics.jsonl"
        if metrics.exists() and metrics.read_text().strip():
            last = json.loads(metrics.read_text().strip().splitlines()[-1])
            runs.append(
                {
                    "config": json.loads(cfg_path.read_text()),
                    "last": last,
                    "folder": cfg_path.parent,
                }
            )
    return runs


DEFINITIONS = {"l2m": "_l2m", "mjnav": ""}  # the metrics record's key suffix


def summarise(runs: list[dict], kind: str, definition: str = "l2m") -> dict[str, dict[str, float]]:
    """Setting → mean and std over seeds of the spatial and object mean F1, under L2M's
    definition (thesis table 4.2: L2M's 9 classes) or mjnav's (every class present)."""
    if definition not in DEFINITIONS:
        raise ValueError(f"definition={definition!r}: use one of {', '.join(DEFINITIONS)}")
    label, suffix = SETTINGS[kind], DEFINITIONS[definition]
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in runs:
        if "occupancy" + suffix not in r["last"]:
            raise ValueError(
                f"{r['folder']}: its metrics.jsonl has no {definition} metrics (recorded by "
                "train_mapper since 2026-12-19); use definition=mjnav or rerun it"
            )
        groups[label(r["config"])].append(r["last"])
    out = {}
    for setting, lasts in groups.items():
        occ = [x["occupancy" + suffix]["f1"] for x in lasts]
        sem = [x["semantic" + suffix]["f1"] for x in lasts]
        out[setting] = {
            "spatial_f1": float(np.mean(occ)),
            "spatial_f1_std": float(np.std(occ)),
            "object_f1": float(np.mean(sem)),
            "object_f1_std": float(np.std(sem)),
            "seeds": len(lasts),
        }
    return dict(sorted(out.items(), key=lambda kv: _natural(kv[0])))


def paired_by_seed(
    runs: list[dict], kind: str, reference: str, definition: str = "l2m", level: float = 0.95
) -> dict[str, dict[str, list[float]]]:
    """Setting → its difference from ``reference`` in spatial and object F1, paired by seed (a
    seed fixes the initial weights and the order of the windows, so runs of one seed differ only
    in the setting): the mean over the shared seeds and its ``level`` t-interval, [mean, lo, hi]
    (lo = hi = None with fewer than two seeds: no interval)."""
    from scipy import stats

    label, suffix = SETTINGS[kind], DEFINITIONS[definition]
    by = defaultdict(dict)
    for r in runs:
        by[label(r["config"])][r["config"]["seed"]] = r["last"]
    if reference not in by:
        raise ValueError(f"no runs of the reference setting {reference!r}; have {sorted(by)}")
    out = {}
    for setting, seeds in sorted(by.items()):
        if setting == reference:
            continue
        shared = sorted(set(seeds) & set(by[reference]))
        row = {}
        for key, name in (("occupancy", "spatial_f1"), ("semantic", "object_f1")):
            d = np.array(
                [
                    seeds[k][key + suffix]["f1"] - by[reference][k][key + suffix]["f1"]
                    for k in shared
                ]
            )
            if len(d) < 2:  # one seed: no interval (not one of zero width); JSON null
                row[name] = [float(d.mean()) if len(d) else None, None, None]
                continue
            half = stats.t.ppf(0.5 + level / 2, len(d) - 1) * d.std(ddof=1) / np.sqrt(len(d))
            row[name] = [float(d.mean()), float(d.mean() - half), float(d.mean() + half)]
        out[setting] = row | {"seeds": len(shared)}
    return out


def plot(summary: dict[str, dict[str, float]], title: str, path: str | Path) -> None:
    """Two panels, spatial and object mean F1 per setting (± std over seeds), each scaled to
    its own data: undertrained CPU runs have object F1 of a few percent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    x = np.arange(len(names))
    fig, axes = plt.subplots(1, 2, figsize=(max(7, 2.4 * len(names)), 3.8))
    for ax, (key, colour, label) in zip(
        axes,
        (("spatial_f1", "tab:blue", "spatial"), ("object_f1", "tab:orange", "object")),
        strict=True,
    ):
        means = [summary[n][key] for n in names]
        stds = [summary[n][key + "_std"] for n in names]
        ax.bar(x, means, 0.6, yerr=stds, color=colour, capsize=3)
        for xi, m in zip(x, means, strict=True):
            ax.annotate(f"{m:.3f}", (xi, m), ha="center", va="bottom", fontsize=8)
        top = max(m + s for m, s in zip(means, stds, strict=True))
        ax.set_ylim(0, min(1.0, 1.25 * top) if top > 0 else 1.0)
        ax.set_xticks(x, names, rotation=20 if len(names) > 3 else 0)
        ax.set_ylabel(f"{label} mean F1 (val)")
        ax.set_title(label)
    seeds = sorted({summary[n]["seeds"] for n in names})
    fig.suptitle(f"{title} ({'/'.join(map(str, seeds))} seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
