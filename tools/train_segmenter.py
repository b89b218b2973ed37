"""Train the RGB → 27-class segmentation network used with ``segmentation=learned``.

    python tools/collect_map_data.py split=train num_houses=10 rgb=true output=outputs/map_data/train_rgb.h5
    python tools/train_segmenter.py data=outputs/map_data/train_rgb.h5 [epochs=10]

Writes outputs/segmenter/segmenter.pt and metrics.json (pixel accuracy, mean IoU / F1 on held-out
frames).
"""

from __future__ import annotations

import json

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.segmenter import SegmenterConfig, run
from mjnav.cli import run_tool

ConfigStore.instance().store(name="train_segmenter_schema", node=SegmenterConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="train_segmenter")
def main(cfg: DictConfig) -> None:
    print(json.dumps(run_tool(run, cfg), indent=1))


if __name__ == "__main__":
    main()
