"""Calibrate the agent's own stop on val map windows: precision and recall of the evidence rule
(observed points of a target class within reach, their share, μ) over a grid of thresholds, and
of the thesis's rule (μ ≥ 0.75 within reach); prints JSON, writes it with a precision-recall plot.

    python tools/calibrate_stop.py data=outputs/map_data/val.h5 checkpoints=weights/l2m_baseline
    python tools/calibrate_stop.py segmentation=gt        # with the simulator's labels

The windows need RGB for ``segmentation=learned`` (collect with ``rgb=true``). With
``write=true`` the chosen thresholds (``min_precision=0.8``: the highest recall at that precision;
else the best F_beta) are stored beside the segmenter (``<segmenter>.stop.json``; for
``segmentation=gt`` ``weights/gt_labels.stop.json``), where the evaluation's agent takes them
from unless ``agent.stop.min_points`` / ``min_share`` / ``min_mu`` are set (docs/policy.md).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import hydra
import matplotlib
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.evaluate import load_ensemble
from mapping.train import segmenter_for
from mjnav.cli import run_tool
from policy.stop_calibration import CalibrationConfig, calibration_path, write_calibration
from policy.stop_calibration import run as calibrate

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mjnav.files import portable, write_json

ConfigStore.instance().store(name="calibrate_stop_schema", node=CalibrationConfig)


def run(cfg: CalibrationConfig) -> dict:
    torch.set_num_threads(max(1, torch.get_num_threads()))
    out = calibrate(
        cfg, load_ensemble(cfg.checkpoints), segmenter_for(cfg.segmentation, cfg.segmenter)
    )
    stats, truth = out.pop("_stats"), out.pop("_truth")
    folder = Path(cfg.output)
    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(folder / "statistics.npz", stats=stats, truth=truth)
    if cfg.write:
        out["written"] = str(
            write_calibration(
                calibration_path(cfg.segmentation, cfg.segmenter),
                out["chosen"],
                {
                    "chosen_by": out["chosen_by"],
                    "windows": out["windows"],
                    "pairs": out["pairs"],
                    "positives": out["positives"],
                    "date": time.strftime("%Y-%m-%d"),
                    "command": "python tools/calibrate_stop.py " + " ".join(sys.argv[1:]),
                }
                | {
                    k: getattr(cfg, k) for k in ("data", "checkpoints", "segmentation", "segmenter")
                },
            )
        )
    write_json(folder / "calibration.json", portable(out | {"config": vars(cfg)}))
    fig, ax = plt.subplots(figsize=(5, 4))
    g = out["grid"]
    ax.scatter(
        [x["recall"] for x in g],
        [x["precision"] for x in g],
        s=6,
        alpha=0.5,
        label="evidence rule grid",
    )
    b, t = out["chosen"], out["thesis_rule"]
    ax.scatter([b["recall"]], [b["precision"]], c="r", label=f"chosen ({out['chosen_by']})")
    ax.scatter([t["recall"]], [t["precision"]], c="k", marker="x", label="thesis μ ≥ 0.75")
    ax.set(xlabel="recall", ylabel="precision", title=f"own stop on {out['windows']} val windows")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(folder / "precision_recall.png", dpi=120)
    return out


@hydra.main(version_base="1.3", config_path="../conf", config_name="calibrate_stop")
def main(cfg: DictConfig) -> None:
    out = run_tool(run, cfg)
    print(json.dumps({k: v for k, v in out.items() if k != "grid"}, indent=1))
    print(f"written to {cfg.output}/calibration.json and precision_recall.png")


if __name__ == "__main__":
    main()
