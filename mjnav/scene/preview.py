"""Pictures of top-down grids in the category palette (for people, not for code)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from mjnav.categories import CATEGORIES, NUM_CATEGORIES
from mjnav.files import atomic_path


def category_palette() -> np.ndarray:
    """(27, 3) uint8 RGB: void black, free-space light grey, structure dark grey, others distinct."""
    rng = np.random.default_rng(7)
    palette = rng.integers(40, 255, size=(NUM_CATEGORIES, 3)).astype(np.uint8)
    palette[CATEGORIES.index("void")] = (0, 0, 0)
    palette[CATEGORIES.index("free-space")] = (220, 220, 220)
    palette[CATEGORIES.index("structure")] = (90, 90, 90)
    return palette


def colourise(grid: np.ndarray) -> np.ndarray:
    """(R, C) category ids → (R, C, 3) uint8 RGB, north (+y) up."""
    return category_palette()[grid][::-1]


def write_preview(grid: np.ndarray, path: str | Path, scale: int = 4) -> None:
    """Save a category grid as a PNG, each cell ``scale`` pixels wide."""
    rgb = colourise(grid)
    rgb = cv2.resize(
        rgb, (rgb.shape[1] * scale, rgb.shape[0] * scale), interpolation=cv2.INTER_NEAREST
    )
    with atomic_path(path) as tmp:
        cv2.imwrite(str(tmp), rgb[..., ::-1])
