"""Offscreen rendering with one GL context per process: RGB + metric depth, face occlusion.

    from pipelines.render import Renderer
    renderer = Renderer(640, 480)          # one GL context, reused for every scene
    renderer.bind(scene)                   # uploads the scene's meshes and textures
    frame = renderer.render()              # Frame(rgb uint8 HxWx3, depth float32 metres)
    occlusion, face_pixels = renderer.face_occlusion()

`MUJOCO_GL` defaults to egl; set it to osmesa before importing this module to use OSMesa.
"""

from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass
from functools import cache

os.environ.setdefault("MUJOCO_GL", "egl")
# Mesa llvmpipe rasterises in the calling thread: identical pixels, and ~20% faster per worker than
# one raster thread (no hand-off per frame); parallelism comes from one worker per core.
os.environ.setdefault("LP_NUM_THREADS", "0")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from pipelines.scene import GROUP_BACKDROP, GROUP_FACE_MASK, GROUP_HUMAN, GROUP_OCCLUDER, Scene  # noqa: E402

MAX_GEOMS = 4000


@dataclass(frozen=True)
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres along the view axis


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
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.vscene = mujoco.MjvScene(model, MAX_GEOMS)
        self.camera.fixedcamid = scene.camera_id

    def _draw(self, option: mujoco.MjvOption, segment: bool) -> None:
        assert self.scene is not None and self.vscene is not None, "call bind(scene) first"
        mujoco.mjv_updateScene(self.scene.model, self.scene.data, option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.vscene)
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self.vscene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = not segment
        mujoco.mjr_render(self.viewport, self.vscene, self.context)

    def render(self) -> Frame:
        """RGB and metric depth of the full scene from the drone camera, in one pass."""
        self._draw(self.options["color"], segment=False)
        mujoco.mjr_readPixels(self._rgb, self._depth, self.viewport, self.context)
        model = self.scene.model
        near = model.vis.map.znear * model.stat.extent
        far = model.vis.map.zfar * model.stat.extent
        depth = near / (1.0 - self._depth * (1.0 - near / far))
        return Frame(rgb=np.flipud(self._rgb).copy(), depth=np.flipud(depth).astype(np.float32))

    def _mask_pixels(self, option: str) -> int:
        """Pixels showing the face mask when the given geom groups are drawn."""
        self._draw(self.options[option], segment=True)
        mujoco.mjr_readPixels(self._rgb, None, self.viewport, self.context)
        ids = self._rgb[..., 0].astype(np.int32) | (self._rgb[..., 1].astype(np.int32) << 8) | (self._rgb[..., 2].astype(np.int32) << 16)
        face_segid = self._face_segid()
        return int(np.count_nonzero(ids == face_segid + 1)) if face_segid >= 0 else 0

    def _face_segid(self) -> int:
        for index in range(self.vscene.ngeom):
            geom = self.vscene.geoms[index]
            if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and self.scene.model.geom_group[geom.objid] == GROUP_FACE_MASK:
                return int(geom.segid)
        return -1

    def face_occlusion(self) -> tuple[float, int]:
        """(fraction of face pixels hidden by occluders, face pixels in view without occluders)."""
        total = self._mask_pixels("face")
        if total == 0:
            return 0.0, 0
        visible = self._mask_pixels("face_and_occluders")
        return float(np.clip(1.0 - visible / total, 0.0, 1.0)), total

    def close(self) -> None:
        if self.context is not None:
            self.context.free()
            self.context = None
        self.gl.free()
