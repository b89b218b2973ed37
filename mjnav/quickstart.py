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
from mjnav.scene.preview import category_palette, colourise
from mjnav.scene.snapshots import SnapshotRenderer, room_poses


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


def depth_image(depth: np.ndarray, max_depth_m: float) -> np.ndarray:
    """(H, W) metres → (H, W, 3) uint8 RGB, near = bright."""
    scaled = np.clip(depth / max_depth_m, 0, 1)
    return cv2.applyColorMap((255 * (1 - scaled)).astype(np.uint8), cv2.COLORMAP_INFERNO)[..., ::-1]


def top_down(bundle, poses: list[tuple[float, float, float]], scale: int = 4) -> np.ndarray:
    """The semantic grid with each camera drawn as an arrow, north up, RGB."""
    img = cv2.resize(
        colourise(bundle.semantic), None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST
    )
    spec, h = bundle.sem_spec, bundle.semantic.shape[0]
    for x, y, yaw in poses:
        r, c = spec.to_cell(np.array([x, y]))
        p = (int((c + 0.5) * scale), int((h - r - 0.5) * scale))
        q = (int(p[0] + 12 * np.cos(yaw)), int(p[1] - 12 * np.sin(yaw)))
        cv2.arrowedLine(img, p, q, (255, 0, 0), 2, tipLength=0.4)
    return img


def contact_sheet(frames, max_depth_m: float) -> np.ndarray:
    """One row per view: RGB | depth | semantic categories."""
    palette = category_palette()
    rows = [
        np.concatenate(
            [frames.rgb[k], depth_image(frames.depth[k], max_depth_m), palette[frames.category[k]]],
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
        cv2.imwrite(str(out / f"{path.name}_topdown.png"), top_down(bundle, poses)[..., ::-1])
    return out
