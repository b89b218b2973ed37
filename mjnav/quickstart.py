"""The embedded default job (until the navigation pipeline lands): generate the default val
houses (cached under scenes/val) and render views of every room to image files."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from mjnav.scene.generate import GenerateConfig
from mjnav.scene.generate import run as generate
from mjnav.scene.loader import load_bundle
from mjnav.scene.snapshots import SnapshotRenderer, room_poses
from mjnav.viz import depth_image, semantic_image, top_down


@dataclass
class QuickstartConfig:
    """Schema of ``conf/quickstart.yaml``."""

    houses: GenerateConfig = field(
        default_factory=lambda: GenerateConfig(split="val", num_houses=2)
    )
    views_per_room: int = 2
    width: int = 320
    height: int = 240
    hfov_deg: float = 79.0
    max_depth_m: float = 10.0
    output: str = "outputs/quickstart"


def contact_sheet(frames, max_depth_m: float) -> np.ndarray:
    """One row per view: RGB | depth | semantic categories."""
    rows = [
        np.concatenate(
            [
                frames.rgb[k],
                depth_image(frames.depth[k], max_depth_m),
                semantic_image(frames.category[k]),
            ],
            1,
        )
        for k in range(len(frames.depth))
    ]
    return np.concatenate(rows, 0)


def run(cfg: QuickstartConfig) -> Path:
    """Generate (or reuse) the houses, render them, return the output folder."""
    out = Path(cfg.output)
    out.mkdir(parents=True, exist_ok=True)
    for path in generate(cfg.houses):
        bundle = load_bundle(path)
        poses = room_poses(bundle, cfg.views_per_room)
        with SnapshotRenderer(bundle, poses, cfg.width, cfg.height, cfg.hfov_deg) as renderer:
            frames = renderer.render(rgb=True)
        cv2.imwrite(
            str(out / f"{path.name}_views.png"), contact_sheet(frames, cfg.max_depth_m)[..., ::-1]
        )
        cv2.imwrite(
            str(out / f"{path.name}_topdown.png"), top_down(bundle, np.array(poses))[..., ::-1]
        )
    return out
