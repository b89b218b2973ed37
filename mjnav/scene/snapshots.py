"""Looking at a bundle: camera poses in each room and RGB / depth / semantic frames from MuJoCo's
classic offscreen renderer. The batched, agent-mounted renderer is the simulator's; this is the
single-camera path for previews, checks and benchmarks.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from mjnav.camera import add_camera, intrinsics, optical_to_world, pixel_rays  # noqa: E402
from mjnav.scene.bundle import VISUAL_GROUP  # noqa: E402
from mjnav.scene.loader import SceneBundle  # noqa: E402

CAMERA_HEIGHT_M = 1.25


@dataclass
class Frames:
    """Batch-first frames of N views: rgb (N, H, W, 3) uint8, depth (N, H, W) float32 m,
    instance (N, H, W) int32 object ids (0: none), category (N, H, W) uint8; K (3, 3)."""

    rgb: np.ndarray | None
    depth: np.ndarray
    instance: np.ndarray
    category: np.ndarray
    K: np.ndarray


def room_poses(bundle: SceneBundle, per_room: int = 1) -> list[tuple[float, float, float]]:
    """(x, y, yaw) standing poses: the navigable cell nearest each room's centre, facing along
    the room's longer side, then turned by 360°/per_room for each further view."""
    centres = bundle.nav_spec.centres()[bundle.navigation]
    poses = []
    for room in bundle.manifest["rooms"]:
        x0, y0, x1, y1 = room["rect"]
        target = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
        if len(centres) == 0:
            continue
        x, y = centres[np.argmin(np.linalg.norm(centres - target, axis=1))]
        yaw0 = 0.0 if (x1 - x0) >= (y1 - y0) else np.pi / 2
        poses += [(float(x), float(y), yaw0 + k * 2 * np.pi / per_room) for k in range(per_room)]
    return poses


class SnapshotRenderer:
    """Fixed cameras at given poses in a bundle, rendered with ``mujoco.Renderer``.

    Use as a context manager; ``render()`` returns :class:`Frames` for all cameras.
    """

    def __init__(
        self,
        bundle: SceneBundle,
        poses: list[tuple[float, float, float]],
        width: int = 128,
        height: int = 128,
        hfov_deg: float = 79.0,
        camera_height_m: float = CAMERA_HEIGHT_M,
    ):
        self.bundle, self.poses, self.width, self.height = bundle, poses, width, height
        spec = mujoco.MjSpec.from_file(str(bundle.path / "scene.xml"))
        for k, (x, y, yaw) in enumerate(poses):
            add_camera(
                spec, f"snap{k}", np.array([x, y, camera_height_m]), yaw, hfov_deg, width, height
            )
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        self.K = intrinsics(hfov_deg, width, height)
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 0
        self.option.geomgroup[VISUAL_GROUP] = 1
        self.geom_instance = bundle.geom_object_id
        self.geom_category = bundle.geom_category_id

    def __enter__(self) -> SnapshotRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.renderer.close()

    def _pass(self, camera: int, mode: str) -> np.ndarray:
        r = self.renderer
        r.disable_depth_rendering()
        r.disable_segmentation_rendering()
        if mode == "depth":
            r.enable_depth_rendering()
        elif mode == "segmentation":
            r.enable_segmentation_rendering()
        r.update_scene(self.data, camera=camera, scene_option=self.option)
        return r.render()

    def render(self, rgb: bool = True) -> Frames:
        n, h, w = len(self.poses), self.height, self.width
        out_rgb = np.zeros((n, h, w, 3), np.uint8) if rgb else None
        depth = np.zeros((n, h, w), np.float32)
        instance = np.zeros((n, h, w), np.int32)
        category = np.zeros((n, h, w), np.uint8)
        for k in range(n):
            seg = self._pass(k, "segmentation")
            geom = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)
            instance[k] = np.where(geom >= 0, self.geom_instance[geom], 0)
            category[k] = np.where(geom >= 0, self.geom_category[geom], 0)
            depth[k] = self._pass(k, "depth")
            if rgb:
                out_rgb[k] = self._pass(k, "rgb")
        return Frames(out_rgb, depth, instance, category, self.K)

    def ray_cast(self, camera: int) -> tuple[np.ndarray, np.ndarray]:
        """Independent check: depth (H, W) along the optical axis and geom ids (H, W) from
        ``mj_multiRay`` through every pixel centre of ``camera``."""
        rays = pixel_rays(self.K, self.width, self.height).reshape(-1, 3)
        R = self.data.cam_xmat[camera].reshape(3, 3)
        world = optical_to_world(rays, R)
        norm = np.linalg.norm(world, axis=1, keepdims=True)
        unit = world / norm
        geomid = np.zeros(len(unit), np.int32)
        dist = np.zeros(len(unit))
        groups = np.zeros(6, np.uint8)
        groups[VISUAL_GROUP] = 1
        mujoco.mj_multiRay(
            self.model,
            self.data,
            self.data.cam_xpos[camera].copy(),
            unit.ravel().copy(),
            groups,
            1,
            -1,
            geomid,
            dist,
            None,
            len(unit),
            100.0,
        )
        depth = np.where(geomid >= 0, dist / norm[:, 0], np.inf)  # along the optical axis
        return depth.reshape(self.height, self.width), geomid.reshape(self.height, self.width)
