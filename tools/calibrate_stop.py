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
Schema and logic: :mod:`policy.stop_calibration`.
"""

from __future__ import annotations

import json
import sys

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from policy.stop_calibration import CalibrationConfig, calibrate_and_write

ConfigStore.instance().store(name="calibrate_stop_schema", node=CalibrationConfig)


def run(cfg: CalibrationConfig) -> dict:
    return calibrate_and_write(cfg, "python tools/calibrate_stop.py " + " ".join(sys.argv[1:]))


@hydra.main(version_base="1.3", config_path="../conf", config_name="calibrate_stop")
def main(cfg: DictConfig) -> None:
    out = run_tool(run, cfg)
    print(json.dumps({k: v for k, v in out.items() if k != "grid"}, indent=1))
    print(f"written to {cfg.output}/calibration.json and precision_recall.png")


if __name__ == "__main__":
    main()
