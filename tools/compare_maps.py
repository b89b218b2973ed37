"""Two ensembles evaluated on the same map windows, compared window by window; prints JSON.

    python tools/compare_maps.py a=outputs/mapper_eval/best.json b=outputs/mapper_eval/baseline.json

Reads the two ``tools/eval_mapper.py`` outputs (``eval.json`` and the ``*_confusion.npz`` beside
it: each window's confusion matrices and house). For occupancy and semantics, Acc / IoU / F1
under L2M's definition (table 4.2) and mjnav's: each side's value and the paired difference
a − b with a 95 % cluster-bootstrap interval over houses (windows of one house are resampled
together: they are not independent) and its verdict (``higher`` / ``lower`` when the interval
excludes 0, else ``not distinguishable``); per-class F1 and the uncertainty AUROCs of both, and
σ's AUROC for errors (binned, from the σ histograms per house) with its paired difference.
"""

from __future__ import annotations

import json

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.compare import CompareMapsConfig, compare
from mjnav.cli import run_tool

ConfigStore.instance().store(name="compare_maps_schema", node=CompareMapsConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="compare_maps")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(compare, cfg), indent=1))


if __name__ == "__main__":
    main()
