"""Segmenters scored on the same val frames, per class, paired over houses; prints JSON.

    python tools/eval_segmenter.py data=outputs/map_data/val_paths.h5 \
        '+segmenters={mine: outputs/segmenter/segmenter.pt}'

``segmenters`` starts with the shipped ``segmenter_paths`` (weights/segmenter_paths.pt), the
baseline; ``+segmenters={…}`` adds to it (``~segmenters.segmenter_paths`` drops it).

Every segmenter labels the same frames (whole windows of ``data`` up to ``frames``, seeded) with
the weights it runs with online (``for_inference()``). Per class and as means over the five
target classes and L2M's nine: IoU with a 95 % cluster-bootstrap interval over houses, and
each segmenter minus the first (``baseline=``) paired on the same houses. Writes ``output``
(JSON) and the per-house confusion matrices beside it. Schema:
mapping.segmenter_eval.SegEvalConfig.
"""

from __future__ import annotations

import json

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.segmenter_eval import SegEvalConfig, run
from mjnav.cli import run_tool

ConfigStore.instance().store(name="eval_segmenter_schema", node=SegEvalConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="eval_segmenter")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
