"""Pictures for people: depth colour maps, category palettes, top-down maps with paths."""

from __future__ import annotations

import cv2
import numpy as np

from mjnav.scene.loader import SceneBundle
from mjnav.scene.preview import category_palette, colourise


def depth_image(depth: np.ndarray, max_depth_m: float) -> np.ndarray:
    """(H, W) metres → (H, W, 3) uint8 RGB, near = bright, invalid (0) = black."""
    scaled = np.clip(depth / max_depth_m, 0, 1)
    img = cv2.applyColorMap((255 * (1 - scaled)).astype(np.uint8), cv2.COLORMAP_INFERNO)[..., ::-1]
    img[depth <= 0] = 0
    return img


def semantic_image(category: np.ndarray) -> np.ndarray:
    """(H, W) category ids → (H, W, 3) uint8 RGB in the category palette."""
    return category_palette()[category]


def top_down(
    bundle: SceneBundle, poses: np.ndarray, path: np.ndarray | None = None, scale: int = 4
) -> np.ndarray:
    """The bundle's semantic grid (north up) with a path (K, 2) and each pose (x, y, yaw) as an
    arrow; RGB uint8."""
    img = np.ascontiguousarray(
        cv2.resize(
            colourise(bundle.semantic), None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST
        )
    )
    spec, h = bundle.sem_spec, bundle.semantic.shape[0]

    def pixel(xy: np.ndarray) -> np.ndarray:
        rc = (np.asarray(xy) - spec.origin) / spec.cell_m
        return np.stack([rc[..., 0] * scale, (h - rc[..., 1]) * scale], -1).astype(np.int32)

    if path is not None and len(path) > 1:
        cv2.polylines(img, [pixel(path[:, :2]).reshape(-1, 1, 2)], False, (0, 90, 255), 2)
    for x, y, yaw in np.atleast_2d(poses):
        p = pixel(np.array([x, y]))
        q = (int(p[0] + 14 * np.cos(yaw)), int(p[1] - 14 * np.sin(yaw)))
        cv2.arrowedLine(img, tuple(int(v) for v in p), q, (255, 0, 0), 2, tipLength=0.4)
    return img


def fit_height(img: np.ndarray, height: int) -> np.ndarray:
    """Resize keeping the aspect ratio."""
    width = max(1, int(round(img.shape[1] * height / img.shape[0])))
    return cv2.resize(img, (width, height), interpolation=cv2.INTER_AREA)
