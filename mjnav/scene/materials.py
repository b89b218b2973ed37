"""Material palette of the furniture library: name → RGBA. One MuJoCo material per name."""

from __future__ import annotations

import numpy as np

PALETTE: dict[str, tuple[float, float, float, float]] = {
    "wood_light": (0.78, 0.64, 0.45, 1.0),
    "wood_mid": (0.60, 0.42, 0.26, 1.0),
    "wood_dark": (0.36, 0.24, 0.15, 1.0),
    "wood_white": (0.92, 0.91, 0.88, 1.0),
    "fabric_grey": (0.55, 0.56, 0.58, 1.0),
    "fabric_blue": (0.25, 0.35, 0.55, 1.0),
    "fabric_green": (0.34, 0.47, 0.36, 1.0),
    "fabric_beige": (0.80, 0.74, 0.62, 1.0),
    "fabric_red": (0.62, 0.22, 0.20, 1.0),
    "fabric_charcoal": (0.22, 0.23, 0.25, 1.0),
    "linen": (0.93, 0.92, 0.88, 1.0),
    "porcelain": (0.96, 0.96, 0.97, 1.0),
    "metal": (0.70, 0.72, 0.74, 1.0),
    "metal_dark": (0.25, 0.26, 0.28, 1.0),
    "black": (0.06, 0.06, 0.07, 1.0),
    "glass": (0.75, 0.85, 0.90, 0.35),
    "leaves": (0.20, 0.45, 0.18, 1.0),
    "leaves_dark": (0.12, 0.32, 0.14, 1.0),
    "terracotta": (0.70, 0.38, 0.24, 1.0),
    "ceramic_white": (0.90, 0.90, 0.86, 1.0),
    "stone": (0.62, 0.60, 0.57, 1.0),
    "stone_dark": (0.30, 0.29, 0.28, 1.0),
    "brick": (0.58, 0.30, 0.22, 1.0),
    "art_warm": (0.85, 0.55, 0.25, 1.0),
    "art_cool": (0.30, 0.55, 0.75, 1.0),
    "art_mixed": (0.65, 0.35, 0.55, 1.0),
    "towel_white": (0.95, 0.95, 0.93, 1.0),
    "towel_blue": (0.45, 0.62, 0.80, 1.0),
    "clothes_mixed": (0.40, 0.30, 0.50, 1.0),
    "clothes_denim": (0.22, 0.30, 0.48, 1.0),
    "rubber": (0.12, 0.12, 0.12, 1.0),
    # Structure
    "wall": (0.88, 0.86, 0.82, 1.0),
    "floor": (0.55, 0.45, 0.35, 1.0),
    "floor_tile": (0.78, 0.78, 0.76, 1.0),
    "ceiling": (0.95, 0.95, 0.95, 1.0),
    "door_frame": (0.80, 0.78, 0.74, 1.0),
}

WOODS = ("wood_light", "wood_mid", "wood_dark", "wood_white")
FABRICS = (
    "fabric_grey",
    "fabric_blue",
    "fabric_green",
    "fabric_beige",
    "fabric_red",
    "fabric_charcoal",
)
ARTS = ("art_warm", "art_cool", "art_mixed")


def rgba(name: str) -> np.ndarray:
    """(4,) RGBA of a palette material; raises KeyError naming the known ones."""
    try:
        return np.array(PALETTE[name], dtype=float)
    except KeyError:
        raise KeyError(f"unknown material '{name}'; known: {', '.join(PALETTE)}") from None
