"""Convert a mesh, a glTF/GLB scene or a room scan into a scene bundle.

    python tools/convert.py input=<file> output=<bundle dir> [category=<name>] [unit_scale=<float>]
        [up_axis=y|z] [mode=auto|mesh|scene|room] [categories=<json>] [overwrite=true]

glTF files are Y-up: pass up_axis=y. unit_scale is metres per file unit (0.001 for mm).
"""

from __future__ import annotations

import warnings

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from mjnav.importers.convert import USAGE, ConvertConfig, run, summary


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> str:
    return f"warning: {message}\n"


warnings.formatwarning = _one_line_warning
ConfigStore.instance().store(name="convert_schema", node=ConvertConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="convert")
def main(cfg: DictConfig) -> None:
    out = run_tool(run, cfg, usage=USAGE)
    if out is None:
        return
    print(out)
    bundles = [out] if (out / "manifest.json").is_file() else sorted(out.glob("*/manifest.json"))
    for b in bundles:  # (a folder converted: one line per bundle)
        folder = b if b == out else b.parent
        print(("" if folder == out else f"{folder.name}: ") + summary(folder))


if __name__ == "__main__":
    main()
