"""Learning curves: validation occupancy / semantic F1 per epoch of every member of one or more
training runs (their metrics.jsonl), against optimiser steps.

    python tools/plot_training.py '+runs={baseline: outputs/mapper/baseline, best: outputs/mapper/best}' \\
        output=docs/figures/learning_curves.png [definition=l2m]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.curves import plot_curves
from mjnav.cli import run_tool


@dataclass
class PlotTrainingConfig:
    runs: dict[str, str] = field(default_factory=dict)  # label → run folder
    output: str = "outputs/learning_curves.png"
    definition: str = "mjnav"  # whose F1: mjnav (class mean over the classes present) or l2m


ConfigStore.instance().store(name="plot_training_schema", node=PlotTrainingConfig)


def run(cfg: PlotTrainingConfig):
    if not cfg.runs:
        raise ValueError("runs is empty: pass '+runs={label: <run folder>}'")
    return plot_curves(dict(cfg.runs), cfg.output, cfg.definition)


@hydra.main(version_base="1.3", config_path="../conf", config_name="plot_training")
def main(cfg: DictConfig) -> None:
    print(run_tool(run, cfg))


if __name__ == "__main__":
    main()
