"""A colour atlas: every palette material as a flat block of one texture, so each object's
opaque parts become one textured mesh (one geom, one draw call) instead of one per material.

On a CPU rasteriser the cost of a view grows with the number of geoms drawn (≈ 4 µs each here),
so this halves the visual geoms of a generated house. Every face of a material maps to the centre
of that material's block, so its colour is exact at any distance (all mip levels up to the
block's size agree).
"""

from __future__ import annotations

import numpy as np
import trimesh

from mjnav.scene.materials import PALETTE

BLOCK_PX = 8
COLUMNS = 8
NAMES: tuple[str, ...] = tuple(sorted(PALETTE))
TEXTURE_NAME = "palette"
MATERIAL_NAME = "palette"


def is_opaque(material: str) -> bool:
    return PALETTE[material][3] >= 0.999


def atlas_image() -> np.ndarray:
    """(H, W, 3) uint8 RGB, row 0 at the top."""
    rows = int(np.ceil(len(NAMES) / COLUMNS))
    img = np.zeros((rows * BLOCK_PX, COLUMNS * BLOCK_PX, 3), np.uint8)
    for i, name in enumerate(NAMES):
        r, c = divmod(i, COLUMNS)
        rgb = np.round(np.array(PALETTE[name][:3]) * 255).astype(np.uint8)
        img[r * BLOCK_PX : (r + 1) * BLOCK_PX, c * BLOCK_PX : (c + 1) * BLOCK_PX] = rgb
    return img


def texcoord(material: str) -> tuple[float, float]:
    """(u, v) of the centre of a material's block; v = 0 at the image's bottom row (OBJ)."""
    rows = int(np.ceil(len(NAMES) / COLUMNS))
    r, c = divmod(NAMES.index(material), COLUMNS)
    return (c + 0.5) / COLUMNS, 1.0 - (r + 0.5) / rows


def merge_opaque(visuals: dict[str, trimesh.Trimesh]) -> tuple[trimesh.Trimesh, np.ndarray] | None:
    """The opaque materials' meshes as one mesh and its per-vertex texture coordinates (V, 2)."""
    opaque = [(m, mesh) for m, mesh in sorted(visuals.items()) if is_opaque(m)]
    if not opaque:
        return None
    merged = trimesh.util.concatenate([mesh for _, mesh in opaque])
    uv = np.concatenate([np.tile(texcoord(m), (len(mesh.vertices), 1)) for m, mesh in opaque])
    return merged, uv
