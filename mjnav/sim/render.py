"""Batched rendering of many agent cameras in one world with MuJoCo's classic renderer.

All views are drawn as tiles of one offscreen framebuffer and read back with one
``mjr_readPixels`` per pass: a segmentation pass gives the instance / category ids and, from the
same depth buffer, metric depth; an RGB pass is drawn only when asked. Scenes are static, so the
visual scene of each room — the geoms of the rooms visible from it (see
:mod:`mjnav.sim.visibility`) — is built once; per step each agent only updates its camera.
Worlds with moving visual geoms (loose objects) are re-built every step without culling.

One GL context per process: create the renderer in the process (or spawned worker) that uses it.
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict

import mujoco
import numpy as np

from mjnav.errors import MjnavError
from mjnav.geometry import wrap_angle
from mjnav.scene.bundle import VISUAL_GROUP
from mjnav.sim.visibility import potentially_visible_rooms, room_of, visible_in_wedge

BACKEND_PACKAGES = {"egl": "libegl1 (and libgl1)", "osmesa": "libosmesa6"}


class RenderBackendError(MjnavError, RuntimeError):
    """The OpenGL backend could not start."""


def make_gl_context(width: int, height: int) -> mujoco.GLContext:
    """An offscreen GL context for ``MUJOCO_GL`` (egl by default), made current."""
    backend = os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        ctx = mujoco.GLContext(width, height)
        ctx.make_current()
    except Exception as e:  # noqa: BLE001 - each backend fails its own way
        package = BACKEND_PACKAGES.get(backend, "an OpenGL library")
        raise RenderBackendError(
            f"MUJOCO_GL={backend} could not start ({e}); install Debian's {package}, or set "
            "MUJOCO_GL=osmesa (needs libosmesa6) or MUJOCO_GL=egl"
        ) from e
    return ctx


def tile_layout(n: int, width: int, height: int, max_size: int = 4096) -> tuple[int, int]:
    """(columns, rows) of a near-square grid of ``n`` tiles that fits ``max_size``."""
    cols = max(1, math.ceil(math.sqrt(n)))
    while cols * width > max_size and cols > 1:
        cols -= 1
    rows = math.ceil(n / cols)
    if rows * height > max_size:
        raise MjnavError(
            f"{n} views of {width}×{height} do not fit a {max_size}² framebuffer; use more workers"
        )
    return cols, rows


class BatchRenderer:
    """Renders the cameras ``camera_ids`` of ``model`` into batch-first arrays.

    geom_instance / geom_category / geom_room: (ngeom,) object id, category id and room id (-1:
    structure, always drawn) per model geom. With ``rooms`` and their potentially visible sets
    ``pvs``, each (room, heading bin) gets its own pre-built scene holding only the geoms that a
    camera in that room facing into that bin can see.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera_ids: list[int],
        width: int,
        height: int,
        geom_instance: np.ndarray,
        geom_category: np.ndarray,
        geom_room: np.ndarray | None = None,
        rooms: list[dict] | None = None,
        pvs: dict[int, set[int]] | None = None,
        hfov_deg: float = 79.0,
        heading_bins: int = 18,
        cell_m: float = 1.5,
        cache_size: int = 1024,
    ):
        self.model, self.cameras, self.width, self.height = model, camera_ids, width, height
        self.cols, self.rows = tile_layout(len(camera_ids), width, height)
        fb_w, fb_h = self.cols * width, self.rows * height
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, fb_w)
        model.vis.global_.offheight = max(model.vis.global_.offheight, fb_h)
        self.gl = make_gl_context(fb_w, fb_h)
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.full_viewport = mujoco.MjrRect(0, 0, fb_w, fb_h)
        self._rgb = np.zeros((fb_h, fb_w, 3), np.uint8)
        self._depth = np.zeros((fb_h, fb_w), np.float32)
        # segid + 1 = r + 256 g (fewer than 65,535 geoms): a little-endian uint16 view of the
        # first two bytes of each pixel, read in place
        self._segids = np.ndarray((fb_h, fb_w), np.uint16, buffer=self._rgb, strides=(fb_w * 3, 3))
        if model.ngeom >= 65535:
            raise MjnavError(
                f"{model.ngeom} geoms: segmentation decoding supports fewer than 65,535"
            )
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 0
        self.option.geomgroup[VISUAL_GROUP] = 1
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = camera_ids[0]
        self.geom_instance, self.geom_category = geom_instance, geom_category
        self.rooms = rooms or []
        self.heading_bins, self.hfov = heading_bins, np.deg2rad(hfov_deg)
        self.cell_m, self.cache_size = cell_m, cache_size
        visual = model.geom_group == VISUAL_GROUP
        self.dynamic = bool(np.any(model.body_dofnum[model.geom_bodyid[visual]] > 0))
        self.data0 = mujoco.MjData(model)
        mujoco.mj_forward(model, self.data0)
        # segid + 1 → instance / category, with segid = the model's geom id in every scene
        self.inst_lut = np.zeros(65536, np.int32)
        self.cat_lut = np.zeros(65536, np.uint8)
        self.inst_lut[1 : len(geom_instance) + 1] = geom_instance
        self.cat_lut[1 : len(geom_category) + 1] = geom_category
        self.full_scene = self._new_scene(None)  # everything: dynamic worlds, or no culling
        self.cull = bool(not self.dynamic and geom_room is not None and pvs and self.rooms)
        if self.cull:
            self._geom_room, self._pvs, self._boxes = geom_room, pvs, self._geom_boxes()
            self._visual = model.geom_group == VISUAL_GROUP
            self._room_by_id = {r["id"]: r for r in self.rooms}
        self._cache: OrderedDict = OrderedDict()
        extent = model.stat.extent
        self.near, self.far = model.vis.map.znear * extent, model.vis.map.zfar * extent

    # -- scenes ----------------------------------------------------------------------------------
    def _geom_boxes(self) -> np.ndarray:
        """(ngeom, 4) world x0, y0, x1, y1 of every geom (static scenes)."""
        d, m = self.data0, self.model
        centre = d.geom_xpos + np.einsum(
            "gij,gj->gi", d.geom_xmat.reshape(-1, 3, 3), m.geom_aabb[:, :3]
        )
        half = np.einsum("gij,gj->gi", np.abs(d.geom_xmat.reshape(-1, 3, 3)), m.geom_aabb[:, 3:])
        return np.concatenate([centre[:, :2] - half[:, :2], centre[:, :2] + half[:, :2]], 1)

    def _culled_scene(
        self, room_id: int, cell: tuple[int, int], heading_bin: int
    ) -> mujoco.MjvScene:
        """The scene for cameras in ``cell`` of room ``room_id`` facing into ``heading_bin``:
        the structure, and the geoms of the rooms visible from there that lie in the wedge of
        directions such a camera can see. Built on first use, kept in a bounded cache."""
        key = (room_id, cell, heading_bin)
        scene = self._cache.get(key)
        if scene is not None:
            self._cache.move_to_end(key)
            return scene
        room = self._room_by_id[room_id]
        x0, y0, x1, y1 = room["rect"]
        c = self.cell_m
        rect = np.array(
            [
                max(x0, cell[0] * c),
                max(y0, cell[1] * c),
                min(x1, (cell[0] + 1) * c),
                min(y1, (cell[1] + 1) * c),
            ]
        )
        bin_w = 2 * np.pi / self.heading_bins
        heading = -np.pi + (heading_bin + 0.5) * bin_w
        half = self.hfov / 2 + bin_w / 2 + np.deg2rad(1.0)
        candidates = self._visual & (
            (self._geom_room < 0) | np.isin(self._geom_room, list(self._pvs.get(room_id, ())))
        )
        keep = candidates & (
            (self._geom_room < 0) | visible_in_wedge(rect, self._boxes, heading, half)
        )
        scene = self._new_scene(keep)
        self._cache[key] = scene
        if len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)
        return scene

    def _new_scene(self, keep: np.ndarray | None) -> mujoco.MjvScene:
        n = self.model.ngeom if keep is None else int(keep.sum())
        scene = mujoco.MjvScene(self.model, maxgeom=n + 10)
        saved = self.model.geom_group.copy()
        if keep is not None:  # hide what this view cannot see, for this one scene update
            self.model.geom_group[~keep & (saved == VISUAL_GROUP)] = 5
        try:
            mujoco.mjv_updateScene(
                self.model,
                self.data0,
                self.option,
                None,
                self.camera,
                mujoco.mjtCatBit.mjCAT_ALL,
                scene,
            )
        finally:
            self.model.geom_group[:] = saved
        self._global_segids(scene)
        return scene

    @staticmethod
    def _global_segids(scene: mujoco.MjvScene) -> None:
        """Make each drawn geom's segmentation id its model geom id (-1 for non-geoms)."""
        for i in range(scene.ngeom):
            g = scene.geoms[i]
            g.segid = g.objid if g.objtype == mujoco.mjtObj.mjOBJ_GEOM else -1

    def scenes_for(self, poses: np.ndarray) -> list[mujoco.MjvScene]:
        """The scene to draw for each camera pose (N, 3) x, y, yaw."""
        full = self.full_scene
        if not self.cull:
            return [full] * len(poses)
        rooms = room_of(self.rooms, poses[:, :2])
        cells = np.floor(poses[:, :2] / self.cell_m).astype(int)
        bins = (
            np.floor((wrap_angle(poses[:, 2]) + np.pi) / (2 * np.pi / self.heading_bins)).astype(
                int
            )
            % self.heading_bins
        )
        return [
            full if r < 0 else self._culled_scene(int(r), (int(c[0]), int(c[1])), int(b))
            for r, c, b in zip(rooms, cells, bins, strict=True)
        ]

    # -- rendering -------------------------------------------------------------------------------
    def _tile(self, k: int) -> tuple[slice, slice]:
        """Rows and columns of tile ``k`` in the bottom-up framebuffer."""
        col, row = k % self.cols, k // self.cols
        r0 = (self.rows - 1 - row) * self.height
        return slice(r0, r0 + self.height), slice(col * self.width, (col + 1) * self.width)

    def _draw(
        self,
        data: mujoco.MjData,
        scenes: list[mujoco.MjvScene],
        segment: bool,
        drawn: list[int],
    ) -> None:
        if self.dynamic:
            mujoco.mjv_updateScene(
                self.model,
                data,
                self.option,
                None,
                self.camera,
                mujoco.mjtCatBit.mjCAT_ALL,
                scenes[0],
            )
            self._global_segids(scenes[0])
        for k in drawn:
            cam, scene = self.cameras[k], scenes[k]
            self.camera.fixedcamid = cam
            mujoco.mjv_updateCamera(self.model, data, self.camera, scene)
            scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
            scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
            if not segment:
                mujoco.mjv_makeLights(self.model, data, scene)
            rows, cols = self._tile(k)
            viewport = mujoco.MjrRect(cols.start, rows.start, self.width, self.height)
            mujoco.mjr_render(viewport, scene, self.context)

    def render(
        self,
        data: mujoco.MjData,
        poses: np.ndarray,
        depth: np.ndarray,
        instance: np.ndarray,
        category: np.ndarray,
        rgb: np.ndarray | None = None,
        skip: np.ndarray | None = None,
    ) -> None:
        """Render every camera into the (N, H, W[, 3]) output arrays (rows top-down).

        poses: (N, 3) camera x, y, yaw in the world (to pick the culled scene). depth: metres
        along the optical axis, 0 where nothing lies within the far plane. ``skip`` (N,) bool:
        cameras not drawn (their output rows are left as they are; the others' images do not
        depend on them).
        """
        # this renderer's GL context first: with several renderers in one thread (the engine
        # batches houses) the current context is whichever was made current last, and drawing
        # with another context's MjrContext reads its framebuffer — another house's images
        self.gl.make_current()
        scenes = self.scenes_for(poses)
        drawn = [k for k in range(len(scenes)) if skip is None or not skip[k]]
        if not drawn:
            return
        self._draw(data, scenes, True, drawn)
        mujoco.mjr_readPixels(self._rgb, self._depth, self.full_viewport, self.context)
        for k in drawn:  # straight from the framebuffer into the outputs
            rows, cols = self._tile(k)
            ids = self._segids[rows, cols][::-1]
            np.take(self.inst_lut, ids, out=instance[k])
            np.take(self.cat_lut, ids, out=category[k])
            self._linear_depth(self._depth[rows, cols][::-1], out=depth[k])
        if rgb is not None:
            self._draw(data, scenes, False, drawn)
            mujoco.mjr_readPixels(self._rgb, None, self.full_viewport, self.context)
            for k in drawn:
                rows, cols = self._tile(k)
                rgb[k] = self._rgb[rows, cols][::-1]

    def _linear_depth(self, z: np.ndarray, out: np.ndarray) -> None:
        """MuJoCo's reversed depth buffer (1 at the near plane, 0 at the far one) → metres."""
        n, f = self.near, self.far
        np.multiply(z, -(1.0 - n / f), out=out)
        out += 1.0
        np.divide(n, out, out=out)
        out[z <= 0.0] = 0.0

    def close(self) -> None:
        self.gl.make_current()  # free this context's GL resources, not the current one's
        self.context.free()
        self.gl.free()


def build_renderer(
    world, camera_ids: list[int], width: int, height: int, cull: bool = True
) -> BatchRenderer:
    """A renderer for the agent cameras of a :class:`~mjnav.sim.world.World`."""
    bundle, model = world.bundle, world.model
    geom_instance = np.zeros(model.ngeom, np.int32)
    geom_category = np.zeros(model.ngeom, np.uint8)
    geom_room = np.full(model.ngeom, -1, np.int32)
    for g in bundle.manifest[
        "geoms"
    ]:  # by name: the world adds agents (and maybe more) to the scene
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g["name"])
        obj = bundle.objects[g["object_id"]]
        geom_instance[gid] = obj["id"]
        geom_category[gid] = bundle.object_category_id[obj["id"]]
        geom_room[gid] = -1 if obj["room_id"] is None else obj["room_id"]
    rooms = bundle.manifest["rooms"] if cull else None
    pvs = potentially_visible_rooms(bundle) if cull else None
    return BatchRenderer(
        model,
        camera_ids,
        width,
        height,
        geom_instance,
        geom_category,
        geom_room,
        rooms,
        pvs,
        hfov_deg=world.cfg.hfov_deg,
    )
