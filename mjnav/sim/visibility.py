"""Potentially visible sets: which rooms a camera anywhere in a room can see, through doors.

Rays are cast in 2-D from points across each room against the walls (structure cells of the
bundle's semantic grid; furniture is ignored, so the sets are conservative). The renderer then
draws, for a camera in room r, only the geoms of the rooms in ``pvs[r]`` (and the structure).
"""

from __future__ import annotations

import numpy as np

from mjnav.categories import CATEGORY_ID
from mjnav.geometry import wrap_angle
from mjnav.scene.loader import SceneBundle


def room_index_grid(bundle: SceneBundle) -> np.ndarray:
    """(R, C) int: room id of each semantic-grid cell centre, -1 outside every room."""
    centres = bundle.sem_spec.centres()
    grid = np.full(bundle.semantic.shape, -1, dtype=np.int32)
    for room in bundle.manifest["rooms"]:
        x0, y0, x1, y1 = room["rect"]
        inside = (
            (centres[..., 0] >= x0)
            & (centres[..., 0] < x1)
            & (centres[..., 1] >= y0)
            & (centres[..., 1] < y1)
        )
        grid[inside] = room["id"]
    return grid


def room_of(bundle_rooms: list[dict], xy: np.ndarray) -> np.ndarray:
    """(N,) room id containing each point (N, 2); -1 where none does."""
    out = np.full(len(xy), -1, dtype=np.int32)
    for room in bundle_rooms:
        x0, y0, x1, y1 = room["rect"]
        inside = (xy[:, 0] >= x0) & (xy[:, 0] < x1) & (xy[:, 1] >= y0) & (xy[:, 1] < y1)
        out[inside & (out < 0)] = room["id"]
    return out


def potentially_visible_rooms(
    bundle: SceneBundle,
    spacing_m: float = 0.5,
    rays: int = 240,
    max_range_m: float = 25.0,
    block: int = 20,
) -> dict[int, set[int]]:
    """Room id → ids of the rooms visible from somewhere in it (itself included)."""
    spec = bundle.sem_spec
    walls = bundle.semantic == CATEGORY_ID["structure"]
    rooms = room_index_grid(bundle)
    angles = np.linspace(0, 2 * np.pi, rays, endpoint=False)
    dirs = np.stack([np.cos(angles), np.sin(angles)], 1)  # (A, 2)
    steps = np.arange(0, max_range_m, spec.cell_m)  # (S,): walls are thicker than a cell
    out: dict[int, set[int]] = {}
    for room in bundle.manifest["rooms"]:
        x0, y0, x1, y1 = room["rect"]
        xs = np.arange(x0 + 0.15, x1 - 0.1, spacing_m)
        ys = np.arange(y0 + 0.15, y1 - 0.1, spacing_m)
        origins = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)  # (P, 2)
        seen = {room["id"]}
        # every ray of every point at once, marched in blocks of steps; a ray is dropped at its
        # first wall (or the grid's edge), so the work follows the rooms' sizes, not the range
        o = np.repeat(origins, len(dirs), 0)  # (P·A, 2)
        d = np.tile(dirs, (len(origins), 1))
        alive = np.arange(len(o))
        for b0 in range(0, len(steps), block):
            if not len(alive):
                break
            st = steps[b0 : b0 + block]
            pts = o[alive, None, :] + st[None, :, None] * d[alive, None, :]  # (R, B, 2)
            rc = spec.to_cell(pts)
            valid = (
                (rc[..., 0] >= 0)
                & (rc[..., 0] < spec.shape[0])
                & (rc[..., 1] >= 0)
                & (rc[..., 1] < spec.shape[1])
            )
            rc = np.clip(rc, 0, np.array(spec.shape) - 1)
            blocked = walls[rc[..., 0], rc[..., 1]] | ~valid
            hit = blocked.any(1)
            first = np.where(hit, blocked.argmax(1), len(st))
            before = np.arange(len(st)) < first[:, None]
            ids = rooms[rc[..., 0], rc[..., 1]][before]
            seen |= set(np.unique(ids[ids >= 0]).tolist())
            alive = alive[~hit]
        out[room["id"]] = seen
    return out


def visible_in_wedge(
    rect: np.ndarray, boxes: np.ndarray, heading: float, half_width: float
) -> np.ndarray:
    """(G,) bool: whether some point of each 2-D box (G, 4) x0, y0, x1, y1 lies within
    ``half_width`` (rad) of ``heading`` as seen from some point of ``rect`` — i.e. may be in the
    horizontal field of view of a level camera anywhere in ``rect``."""
    # The vectors b - a (a in rect, b in a box) form an axis-aligned rectangle per box.
    dx0, dx1 = boxes[:, 0] - rect[2], boxes[:, 2] - rect[0]
    dy0, dy1 = boxes[:, 1] - rect[3], boxes[:, 3] - rect[1]
    overlap = (dx0 <= 0) & (dx1 >= 0) & (dy0 <= 0) & (dy1 >= 0)
    cx = np.stack([dx0, dx1, dx0, dx1], 1)
    cy = np.stack([dy0, dy0, dy1, dy1], 1)
    angles = np.arctan2(cy, cx)  # (G, 4): the directions of the corners
    centre = np.arctan2(cy.mean(1), cx.mean(1))
    rel = wrap_angle(angles - centre[:, None])  # span < π off overlap
    mid = centre + (rel.max(1) + rel.min(1)) / 2
    half_span = (rel.max(1) - rel.min(1)) / 2
    gap = np.abs(wrap_angle(mid - heading))
    return overlap | (gap <= half_span + half_width)
