"""Reading Hydra sweep runs of ``tools/train_mapper.py`` back: each job folder holds its
config.json and metrics.jsonl; settings are grouped and their last-epoch mean F1 (spatial and
object) averaged over seeds — the data of the thesis's figures 4.2–4.4."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

SETTINGS = {
    "loss_weights": lambda c: (
        f"λs/λo={c['loss']['lambda_semantic'] / c['loss']['lambda_occupancy']:g}"
    ),
    "losses": lambda c: f"{c['loss']['occupancy']}/{c['loss']['semantic']}",
    "lstm": lambda c: "LSTM" if c["model"]["lstm"] else "no LSTM",
}


def read_runs(sweep_dir: str | Path) -> list[dict]:
    """(config, last metrics record) of every finished job below ``sweep_dir``."""
    runs = []
    for cfg_path in sorted(Path(sweep_dir).glob("**/config.json")):
        metrics = cfg_path.parent / "metrics.jsonl"
        if metrics.exists() and metrics.read_text().strip():
            last = json.loads(metrics.read_text().strip().splitlines()[-1])
            runs.append({"config": json.loads(cfg_path.read_text()), "last": last})
    return runs


def summarise(runs: list[dict], kind: str) -> dict[str, dict[str, float]]:
    """Setting → mean and std over seeds of the spatial and object mean F1."""
    label = SETTINGS[kind]
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in runs:
        groups[label(r["config"])].append(r["last"])
    out = {}
    for setting, lasts in groups.items():
        occ = [x["occupancy"]["f1"] for x in lasts]
        sem = [x["semantic"]["f1"] for x in lasts]
        out[setting] = {
            "spatial_f1": float(np.mean(occ)),
            "spatial_f1_std": float(np.std(occ)),
            "object_f1": float(np.mean(sem)),
            "object_f1_std": float(np.std(sem)),
            "seeds": len(lasts),
        }
    return dict(sorted(out.items()))


def plot(summary: dict[str, dict[str, float]], title: str, path: str | Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(summary)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(5, 1.4 * len(names)), 4))
    for k, (key, colour) in enumerate((("spatial_f1", "tab:blue"), ("object_f1", "tab:orange"))):
        ax.bar(
            x + (k - 0.5) * 0.38,
            [summary[n][key] for n in names],
            0.38,
            yerr=[summary[n][key + "_std"] for n in names],
            label=key.replace("_f1", " mean F1"),
            color=colour,
            capsize=3,
        )
    ax.set_xticks(x, names)
    ax.set_ylim(0, 1)
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
