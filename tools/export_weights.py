"""Export trained checkpoints for shipping: model weights and config only (no optimizer
state), float16, into ``output`` — a few MB that ``tools/evaluate.py checkpoints=<output>``
loads like the originals.

    python tools/export_weights.py source=outputs/mapper2/best output=weights/l2m_best
    python tools/export_weights.py source=outputs/segmenter2/segmenter.pt output=weights/segmenter.pt
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.export import ExportConfig, export
from mjnav.cli import run_tool

ConfigStore.instance().store(name="export_weights_schema", node=ExportConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="export_weights")
def main(cfg: DictConfig) -> None:
    for p in run_tool(export, cfg):
        print(p, f"{Path(p).stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
