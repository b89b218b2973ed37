"""Calibrate the agent's own stop on whole episodes: replay a grid of evidence rules (thresholds
and ``persist``, the steps in a row they must hold) along logged oracle-stop episodes and count
how each would end — success, a wrong stop, a visit left unstopped; prints JSON, writes it.

    # 1. log the own stop's evidence along oracle-stop episodes the protocol does not use
    python tools/evaluate.py checkpoints=weights/l2m_baseline_history generate.seed=1 \\
        per_combination=20 "oracle_stop=[true]" task.oracle_register=departure \\
        loop.stop_log=true output=outputs/stop_log/seed1
    # 2. replay the grid; write=… stores the best rule as a stop calibration file
    python tools/calibrate_stop_episodes.py "logs=[outputs/stop_log/seed1]" write=<file>.stop.json

The evaluation takes the written file with ``stop_calibration=<file>``. Schema and logic:
:mod:`policy.stop_replay`.
"""

from __future__ import annotations

import json
import sys

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from policy.stop_replay import EpisodeCalibrationConfig, calibrate_episodes

ConfigStore.instance().store(name="calibrate_stop_episodes_schema", node=EpisodeCalibrationConfig)


def run(cfg: EpisodeCalibrationConfig) -> dict:
    return calibrate_episodes(
        cfg, "python tools/calibrate_stop_episodes.py " + " ".join(sys.argv[1:])
    )


@hydra.main(version_base="1.3", config_path="../conf", config_name="calibrate_stop_episodes")
def main(cfg: DictConfig) -> None:
    out = run_tool(run, cfg)
    if out is None:
        return
    print(json.dumps({k: v for k, v in out.items() if k != "grid"}, indent=1))
    print(f"written to {cfg.output}/calibration.json")


if __name__ == "__main__":
    main()
