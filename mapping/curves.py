"""Learning curves of a training run: validation F1 per epoch (and optimiser step) of every
member, read from the run's ``metrics.jsonl``."""

from __future__ import annotations

import json
from pathlib import Path


def read_metrics(path: str | Path) -> dict[int, list[dict]]:
    """member → its epoch records in order (a resumed run's repeated epochs: the last wins). An
    exported fine-tune's history (tools/export_weights.py) holds its ``init`` weights' rows
    first, then its own marked with ``init``: those epochs follow the earlier ones."""
    path = Path(path)
    if path.is_dir():
        path = path / "metrics.jsonl"
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: point at a training run's output folder")
    members: dict[int, dict[tuple[int, int], dict]] = {}
    stages: list[str | None] = [None]  # the runs in the order their rows first appear
    for line in path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            if r.get("init") not in stages:
                stages.append(r["init"])
            key = (stages.index(r.get("init")), int(r["epoch"]))
            members.setdefault(int(r["member"]), {})[key] = r
    return {m: [e[k] for k in sorted(e)] for m, e in sorted(members.items())}


# each F1 definition: the suffix of its record key, its name in a plot's title
DEFINITIONS = {"mjnav": ("", "mjnav's class mean"), "l2m": ("_l2m", "L2M's classes")}


def _definition(definition: str) -> tuple[str, str]:
    if definition not in DEFINITIONS:
        raise ValueError(f"definition={definition!r}: use one of {', '.join(DEFINITIONS)}")
    return DEFINITIONS[definition]


def curve(records: list[dict], part: str, definition: str = "mjnav"):
    """(x, y) of one member's curve: optimiser steps after each epoch (None where the records do
    not count their batches: then epochs 1, 2, …) and the validation ``part`` F1 under
    ``definition`` — ``mjnav`` (the class mean over the classes present) or ``l2m`` (L2M's fixed
    classes, table 4.2); NaN for epochs whose records lack that definition (older runs logged
    only mjnav's), which a plot leaves as a gap."""
    import numpy as np

    key = part + _definition(definition)[0]
    if all("batches" in r for r in records):
        x = np.cumsum([r["batches"] for r in records])
    else:
        x = None
    y = np.array([r[key]["f1"] if key in r else np.nan for r in records], dtype=float)
    return x, y


def plot_curves(runs: dict[str, str | Path], output: str | Path, definition: str = "mjnav") -> Path:
    """Validation occupancy and semantic F1 after each epoch, one line per member and run,
    against optimiser steps (epochs for runs whose records do not count their batches);
    ``runs``: label → run folder (or metrics.jsonl); ``definition``: whose F1 (:func:`curve`).
    Writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    title = _definition(definition)[1]  # (refuses an unknown one before drawing)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    by_steps = True
    for i, (label, folder) in enumerate(runs.items()):
        for k, records in enumerate(read_metrics(folder).values()):
            for ax, part in zip(axes, ("occupancy", "semantic"), strict=True):
                x, y = curve(records, part, definition)
                if x is None:
                    x, by_steps = np.arange(1, len(records) + 1), False
                ax.plot(x, y, marker="o", color=f"C{i}", alpha=0.7, label=label if k == 0 else None)
    for ax, part in zip(axes, ("occupancy", "semantic"), strict=True):
        ax.set_title(f"validation {part} F1 ({title})", fontsize=10)
        ax.set_xlabel("optimiser steps" if by_steps else "epochs (or steps where counted)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=120)
    plt.close(fig)
    return output
