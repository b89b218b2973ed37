"""Pinhole cameras: intrinsics from a horizontal field of view, MuJoCo camera poses, pixel rays.

Image convention: row 0 at the top, pixel (row i, col j) centred at (j + 0.5, i + 0.5); ``K`` maps
camera-frame (x right, y down, z forward) points to pixels. MuJoCo cameras look along their local
-z with +y up; :func:`camera_rotation` builds that frame for a heading and pitch.
"""

from __future__ import annotations

import mujoco
import numpy as np


def vertical_fov_deg(hfov_deg: float, width: int, height: int) -> float:
    """MuJoCo's ``fovy`` (vertical, degrees) for a horizontal field of view ``hfov_deg``."""
    return float(np.rad2deg(2 * np.arctan(np.tan(np.deg2rad(hfov_deg) / 2) * height / width)))


def intrinsics(hfov_deg: float, width: int, height: int) -> np.ndarray:
    """(3, 3) camera matrix K for square pixels and a centred principal point."""
    f = (width / 2) / np.tan(np.deg2rad(hfov_deg) / 2)
    return np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])


def camera_rotation(yaw: float, pitch: float = 0.0) -> np.ndarray:
    """(3, 3) world-from-MuJoCo-camera rotation for a camera facing heading ``yaw`` (rad, about z)
    tilted up by ``pitch`` (rad). Columns: camera x (right), y (up), z (backwards)."""
    forward = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
    right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
    back = -forward
    up = np.cross(back, right)
    return np.stack([right, up, back], axis=1)


def camera_quat(yaw: float, pitch: float = 0.0) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternion of :func:`camera_rotation`."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, camera_rotation(yaw, pitch).ravel())
    return quat


def pixel_rays(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W, 3) ray directions through pixel centres in the optical frame (x right, y down,
    z forward), with z = 1 so that depth along the optical axis = ray parameter."""
    j, i = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    x = (j - K[0, 2]) / K[0, 0]
    y = (i - K[1, 2]) / K[1, 1]
    return np.stack([x, y, np.ones_like(x)], -1)


def optical_to_world(rays: np.ndarray, R_world_cam: np.ndarray) -> np.ndarray:
    """Optical-frame (x right, y down, z forward) vectors (…, 3) → world, for a MuJoCo camera
    rotation (camera x right, y up, z back)."""
    optical_to_mujoco = np.diag([1.0, -1.0, -1.0])
    return rays @ (R_world_cam @ optical_to_mujoco).T


def add_camera(
    spec: mujoco.MjSpec,
    name: str,
    pos: np.ndarray,
    yaw: float,
    hfov_deg: float,
    width: int,
    height: int,
    pitch: float = 0.0,
) -> mujoco.MjsCamera:
    """Add a fixed world camera to ``spec`` with the given horizontal field of view."""
    cam = spec.worldbody.add_camera(name=name, pos=list(pos), quat=list(camera_quat(yaw, pitch)))
    cam.fovy = vertical_fov_deg(hfov_deg, width, height)
    return cam
