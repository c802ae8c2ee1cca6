"""Offscreen rendering with one GL context per process: RGB + metric depth, face occlusion.

    from pipelines.sim.render import Renderer
    renderer = Renderer(640, 480)          # one GL context, reused for every scene
    renderer.bind(scene)                   # uploads the scene's meshes and textures
    renderer.set_window((x0, y0, x1, y1))  # optional: draw only this box of the full frame
    frame = renderer.render()              # Frame(rgb uint8 hxwx3 of the window, origin (x0, y0))
    frame = renderer.read_depth(frame)     # metric depth of the same pixels, only when needed
    occlusion, face_pixels = renderer.face_occlusion()            # two passes: the face mask alone, then with the occluders
    occlusion, face_pixels = renderer.face_occlusion(frame=frame) # one pass, against the colour frame's depth

A window is drawn with an off-centre frustum: the same camera and angular resolution as
the full frame, so its pixels equal the full frame's pixels in that box (to rasteriser
rounding), at a fraction of the fill and read-back cost.

`MUJOCO_GL` defaults to egl; set it to osmesa before importing this module to use OSMesa.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, replace
from functools import cache

import mujoco
import numpy as np

from pipelines.sim.scene import GROUP_BACKDROP, GROUP_FACE_MASK, GROUP_HUMAN, GROUP_OCCLUDER, Scene, focal_length

MAX_GEOMS = 4000
OCCLUSIONS = ("depth", "passes")  # face.occlusion: how face_occlusion measures (data version 1.1 / 1.0)
# face.occlusion = "depth": a face-mask pixel is hidden where the colour frame is nearer than the mask by more than this
# (m). Occluders stand 0.4-1.3 m in front of the face (configs/scenarios); the human's own surface is the mask's surface
# where the mask is visible, so only an occluder, or a part of the human standing this far in front of its face, hides it.
OCCLUSION_DEPTH_TOLERANCE = 0.05
_BOX_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)  # a box's 8 corners


@dataclass(frozen=True)
class Frame:
    rgb: np.ndarray  # (h, w, 3) uint8: the rendered window (the full frame when no window is set)
    depth: np.ndarray | None = None  # (h, w) float32 metres along the view axis, once read
    origin: tuple[int, int] = (0, 0)  # full-frame pixel (x, y) of rgb[0, 0]

    def local(self, box: tuple[float, ...]) -> tuple[float, ...]:
        """A full-frame (x0, y0, x1, y1) box in this frame's pixel coordinates."""
        x, y = self.origin
        return (box[0] - x, box[1] - y, box[2] - x, box[3] - y)


@cache
def _load_triton_before_gl() -> None:
    """PyTorch's triton carries its own LLVM: loaded after Mesa's llvmpipe it crashes the process
    (a segfault on a later `import torchvision`). Loaded first, both work; it costs ~0.2 s."""
    if importlib.util.find_spec("triton") is not None:
        import triton  # noqa: F401


class Renderer:
    def __init__(self, width: int, height: int):
        self.width, self.height = width, height
        _load_triton_before_gl()
        self.gl = mujoco.GLContext(width, height)
        self.gl.make_current()
        self.scene: Scene | None = None
        self.context: mujoco.MjrContext | None = None
        self.vscene: mujoco.MjvScene | None = None
        self.viewport = mujoco.MjrRect(0, 0, width, height)
        self.window: tuple[int, int, int, int] | None = None  # full-frame box being drawn; None: full frame
        self._depth_ready = False  # the GL depth buffer still holds the last colour render
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rgb = np.zeros((height, width, 3), np.uint8)
        self._depth = np.zeros((height, width), np.float32)
        self.options = {name: self._option(groups) for name, groups in (
            ("color", (GROUP_HUMAN, GROUP_OCCLUDER, GROUP_BACKDROP)),
            ("face_and_occluders", (GROUP_OCCLUDER, GROUP_FACE_MASK)),
            ("face", (GROUP_FACE_MASK,)),
        )}

    @staticmethod
    def _option(groups: tuple[int, ...]) -> mujoco.MjvOption:
        option = mujoco.MjvOption()
        option.geomgroup[:] = 0
        for group in groups:
            option.geomgroup[group] = 1
        return option

    def bind(self, scene: Scene) -> None:
        """Upload `scene` to the GL context (about 0.2 s); rendering then needs no recompile."""
        self.gl.make_current()
        if self.context is not None:
            self.context.free()
        model = scene.model
        if model.vis.global_.offwidth < self.width or model.vis.global_.offheight < self.height:
            raise ValueError(f"scene offscreen buffer {model.vis.global_.offwidth}x{model.vis.global_.offheight} is smaller than the renderer {self.width}x{self.height}")
        self.scene = scene
        self._occluder_geoms = np.flatnonzero(model.geom_group == GROUP_OCCLUDER)
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.vscene = mujoco.MjvScene(model, MAX_GEOMS)
        self.camera.fixedcamid = scene.camera_id
        self.set_window(None)

    def set_window(self, box: tuple[int, int, int, int] | None) -> None:
        """Draw only the full-frame pixel box (x0, y0, x1, y1) from now on; None draws the full frame."""
        if box is None:
            self.window, self.viewport = None, mujoco.MjrRect(0, 0, self.width, self.height)
            return
        x0, y0, x1, y1 = (int(v) for v in box)
        if not (0 <= x0 < x1 <= self.width and 0 <= y0 < y1 <= self.height):
            raise ValueError(f"render window {box} does not lie inside the {self.width}x{self.height} frame")
        self.window, self.viewport = (x0, y0, x1, y1), mujoco.MjrRect(0, 0, x1 - x0, y1 - y0)

    def _set_frustum(self) -> None:
        """Narrow the GL camera's frustum to the window: an off-centre slice of the full frustum."""
        x0, y0, x1, y1 = self.window
        for camera in self.vscene.camera:  # both eyes (mjr_render averages them for mono)
            pixel = (camera.frustum_top - camera.frustum_bottom) / self.height  # near-plane size of one pixel
            left, right = (x0 - self.width / 2) * pixel, (x1 - self.width / 2) * pixel
            top, bottom = (self.height / 2 - y0) * pixel, (self.height / 2 - y1) * pixel
            camera.frustum_center = 0.5 * (left + right)
            camera.frustum_width = 0.5 * (right - left)  # MuJoCo's frustum_width is the half width
            camera.frustum_top, camera.frustum_bottom = top, bottom

    def _draw(self, option: mujoco.MjvOption, segment: bool) -> None:
        assert self.scene is not None and self.vscene is not None, "call bind(scene) first"
        mujoco.mjv_updateScene(self.scene.model, self.scene.data, option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.vscene)
        if self.window is not None:
            self._set_frustum()
        self._depth_ready = not segment
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = not segment
        mujoco.mjr_render(self.viewport, self.vscene, self.context)

    def _buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-back buffers of the current viewport's size (views into the full-frame arrays)."""
        h, w = self.viewport.height, self.viewport.width
        return self._rgb.reshape(-1)[: h * w * 3].reshape(h, w, 3), self._depth.reshape(-1)[: h * w].reshape(h, w)

    def _origin(self) -> tuple[int, int]:
        return (0, 0) if self.window is None else self.window[:2]

    def render(self, depth: bool = True) -> Frame:
        """RGB of the scene (the window, if one is set) from the drone camera; metric depth too if `depth`."""
        self._draw(self.options["color"], segment=False)
        rgb, _ = self._buffers()
        mujoco.mjr_readPixels(rgb, None, self.viewport, self.context)
        frame = Frame(rgb=np.flipud(rgb).copy(), origin=self._origin())
        return self.read_depth(frame) if depth else frame

    def read_depth(self, frame: Frame) -> Frame:
        """`frame` with the metric depth of its pixels, read from the last colour render."""
        if not self._depth_ready:
            raise RuntimeError("read_depth() needs the colour render's depth buffer: call it before face_occlusion()")
        _, raw = self._buffers()
        mujoco.mjr_readPixels(None, raw, self.viewport, self.context)
        return replace(frame, depth=self._metres(raw))

    def _metres(self, raw: np.ndarray) -> np.ndarray:
        """GL depth-buffer values (bottom row first) as metres along the view axis, top row first."""
        model = self.scene.model
        near = model.vis.map.znear * model.stat.extent
        far = model.vis.map.zfar * model.stat.extent
        return np.flipud(near / (1.0 - raw * (1.0 - near / far))).astype(np.float32)

    def face_mask(self, option: str = "face") -> np.ndarray | None:
        """(h, w) bool, top row first: the window's pixels that show the face mask when the geom groups of
        `options[option]` are drawn; None when the scene has no face mask in view."""
        return self._segment(option, depth=False)[0]

    def _segment(self, option: str, depth: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(face_mask(option), with `depth` the metric depth of the same pass, read together; else None)."""
        self._draw(self.options[option], segment=True)
        rgb, raw = self._buffers()
        mujoco.mjr_readPixels(rgb, raw if depth else None, self.viewport, self.context)
        face_segid = self._face_segid()
        mask = None
        if face_segid >= 0:
            ids = rgb[..., 0].astype(np.int32) | (rgb[..., 1].astype(np.int32) << 8) | (rgb[..., 2].astype(np.int32) << 16)
            mask = np.flipud(ids == face_segid + 1)
        return mask, self._metres(raw) if depth else None

    def _mask_pixels(self, option: str, face: np.ndarray | None = None) -> tuple[int, bool, tuple[int, int, int, int]]:
        """(face mask pixels when `option`'s groups are drawn (or in `face`, a mask already read), whether any lies
        on the border of a window that is not the frame's edge: then the mask may reach beyond the window, and
        the mask's pixel box (x0, y0, x1, y1) in this window, exclusive ends)."""
        face = self.face_mask(option) if face is None else face
        if face is None or not face.any():
            return 0, False, (0, 0, 0, 0)
        rows, cols = np.flatnonzero(face.any(axis=1)), np.flatnonzero(face.any(axis=0))
        box = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
        if self.window is None:
            return int(np.count_nonzero(face)), False, box
        x0, y0, x1, y1 = self.window
        cut = (x0 > 0 and face[:, 0].any()) or (x1 < self.width and face[:, -1].any()) \
            or (y0 > 0 and face[0].any()) or (y1 < self.height and face[-1].any())
        return int(np.count_nonzero(face)), bool(cut), box

    def _face_segid(self) -> int:
        for index in range(self.vscene.ngeom):
            geom = self.vscene.geoms[index]
            if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and self.scene.model.geom_group[geom.objid] == GROUP_FACE_MASK:
                return int(geom.segid)
        return -1

    def _occlusion(self) -> tuple[float, int] | None:
        """face_occlusion() in the current window; None when the face mask reaches its border."""
        total, cut, face_box = self._mask_pixels("face")
        if cut:
            return None
        if total == 0:
            return 0.0, 0
        if not self._occluders_may_cover(face_box):  # the second pass would find every face pixel visible
            return 0.0, total
        visible, _, _ = self._mask_pixels("face_and_occluders")
        return float(np.clip(1.0 - visible / total, 0.0, 1.0)), total

    def _occluders_may_cover(self, box: tuple[int, int, int, int]) -> bool:
        """Whether an occluder geom's bounding box projects onto the window pixels `box` (x0, y0, x1, y1,
        exclusive ends, this window's pixels); True whenever a box corner lies behind the near plane.
        Fragments lie inside their triangles' projection, so a projected box apart from `box` cannot
        cover a face pixel (1 pixel of margin for rounding)."""
        model, data = self.scene.model, self.scene.data
        geoms = self._occluder_geoms
        if len(geoms) == 0:
            return False
        center, half = model.geom_aabb[geoms, :3], model.geom_aabb[geoms, 3:]
        corners = center[:, None, :] + half[:, None, :] * _BOX_SIGNS[None]  # (G, 8, 3), geom frame
        world = np.einsum("gij,gkj->gki", data.geom_xmat[geoms].reshape(-1, 3, 3), corners) + data.geom_xpos[geoms][:, None, :]
        axes = data.cam_xmat[self.scene.camera_id].reshape(3, 3)
        rel = (world - data.cam_xpos[self.scene.camera_id]) @ axes  # camera frame: x right, y up, looking along -z
        depth = -rel[..., 2]
        if (depth <= model.vis.map.znear * model.stat.extent).any():
            return True
        focal = focal_length(model.cam_fovy[self.scene.camera_id], self.height)
        ox, oy = self._origin()
        px = self.width / 2.0 + focal * rel[..., 0] / depth - ox
        py = self.height / 2.0 - focal * rel[..., 1] / depth - oy
        x0, y0, x1, y1 = box
        apart = (px.max(1) < x0 - 1) | (px.min(1) > x1 + 1) | (py.max(1) < y0 - 1) | (py.min(1) > y1 + 1)
        return not bool(apart.all())

    def _depth_occlusion(self, frame: Frame) -> tuple[float, int] | None:
        """face_occlusion() in the current window from one pass of the face mask alone, read with its depth: a mask
        pixel is hidden where `frame` (the last colour render, with depth) is nearer by more than
        OCCLUSION_DEPTH_TOLERANCE. None when the mask reaches the window's border or the window leaves `frame`."""
        x0, y0, x1, y1 = self.window or (0, 0, self.width, self.height)
        ox, oy = frame.origin
        h, w = frame.depth.shape
        if x0 < ox or y0 < oy or x1 > ox + w or y1 > oy + h:
            return None
        face, mask_depth = self._segment("face", depth=True)
        total, cut, _ = self._mask_pixels("face", face)
        if cut:
            return None
        if total == 0:
            return 0.0, 0
        colour = frame.depth[y0 - oy:y1 - oy, x0 - ox:x1 - ox]
        hidden = np.count_nonzero(face & (colour < mask_depth - OCCLUSION_DEPTH_TOLERANCE))
        return float(hidden / total), total

    def face_occlusion(self, box: tuple[int, int, int, int] | None = None, frame: Frame | None = None) -> tuple[float, int]:
        """(fraction of face pixels hidden by occluders, face pixels in view without occluders).

        Drawn in `box` (a full-frame window around the face mask) or else the current window. Given `frame`, the
        colour render just made (with its depth, before any other pass), one pass of the face mask is compared
        with its depth (face.occlusion = "depth"); else, or where that cannot be measured in `box`, two passes
        count the mask's pixels alone and with the occluders. If the face mask touches the window's border,
        the passes are redone on the full frame, so the numbers never depend on the window. The current
        window is kept for later renders."""
        saved = self.window
        try:
            if frame is not None and frame.depth is not None:
                self.set_window(box or saved)
                measured = self._depth_occlusion(frame)
                if measured is not None:
                    return measured
            for window in (box or saved, None):
                self.set_window(window)
                measured = self._occlusion()
                if measured is not None:
                    return measured
        finally:
            self.set_window(saved)
        raise AssertionError("unreachable: the full frame has no border to cut the face mask")

    def close(self) -> None:
        if self.context is not None:
            self.context.free()
            self.context = None
        self.gl.free()
