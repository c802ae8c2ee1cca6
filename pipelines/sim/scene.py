"""Scene builder: one human, occluders, floor, sky, lights and the drone camera as a MuJoCo model.

    from pipelines.sim.scene import build_scene, Placement
    scene = build_scene(human, [Placement(occluder, pos, quat, 1.0)], camera_config)
    scene.set_camera(position)            # moves the drone camera (no recompile)
    scene.move_occluder(0, pos, quat)     # used by placement bisection

The scene is static: positions are set on the model and `mj_forward` updates poses.
Geom groups: 0 human, 1 occluders, 2 hidden face mask, 3 backdrop.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import mujoco
import numpy as np

from pipelines.assets.humans import Human
from pipelines.assets.occluder import Occluder
from pipelines.sections import CameraSection
from pipelines.sim.grid import FORWARD

GROUP_HUMAN, GROUP_OCCLUDER, GROUP_FACE_MASK, GROUP_BACKDROP = 0, 1, 2, 3
EXTENT = 10.0  # fixed model extent (m): znear/zfar are fractions of it
# The floor is drawn as a grid of quads this far apart (m): 2 m instead of 0.1 m draws 400x fewer
# vertices (~2 ms per frame on llvmpipe) and changes no pixel (directional lights light a plane evenly).
FLOOR_GRID = 2.0


@dataclass(frozen=True)
class Placement:
    occluder: Occluder
    position: np.ndarray  # (3,) world, m
    quaternion: np.ndarray  # (4,) wxyz
    scale: float


@lru_cache(maxsize=64)
def _texture_pixels(path: Path, alpha: bool) -> tuple[bytes, int, int, int]:
    """RGB(A) bytes of a texture file, row-major from the top (what MuJoCo's texture data holds)."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"{path}: not a readable image")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    code = {(3, False): cv2.COLOR_BGR2RGB, (3, True): cv2.COLOR_BGR2RGBA, (4, False): cv2.COLOR_BGRA2RGB, (4, True): cv2.COLOR_BGRA2RGBA}
    image = cv2.cvtColor(image, code[(image.shape[2], alpha)])
    return image.tobytes(), image.shape[1], image.shape[0], 4 if alpha else 3


def _add_mesh_part(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, part, group: int, scale: float = 1.0) -> None:
    mesh = spec.add_mesh(name=name, uservert=part.vert.ravel(), userface=part.face.ravel())
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    if scale != 1.0:
        mesh.scale = [scale] * 3
    kwargs = {}
    texture = getattr(part, "texture", None)
    if texture is not None:
        mesh.usernormal = part.normal.ravel()
        mesh.usertexcoord = part.uv.ravel()
        data, width, height, channels = _texture_pixels(texture, part.alpha)
        tex = spec.add_texture(name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, width=width, height=height, nchannel=channels)
        tex.data = data
        material = spec.add_material(name=f"{name}_mat", rgba=list(part.rgba))
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{name}_tex"
        kwargs["material"] = f"{name}_mat"
    else:
        kwargs["rgba"] = list(part.rgba)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, group=group, contype=0, conaffinity=0, **kwargs)


def _add_backdrop(spec: mujoco.MjSpec) -> None:
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.62, 0.72, 0.85], rgb2=[0.25, 0.28, 0.32], width=256, height=256)
    spec.add_texture(name="floor", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.45, 0.42, 0.38], rgb2=[0.35, 0.33, 0.30], width=256, height=256)
    material = spec.add_material(name="floor", texrepeat=[8, 8])
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, FLOOR_GRID], material="floor", group=GROUP_BACKDROP, contype=0, conaffinity=0)
    spec.worldbody.add_light(pos=[4, 1.5, 4], dir=[-0.7, -0.25, -0.6], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             castshadow=0, diffuse=[0.6, 0.6, 0.6], specular=[0.1, 0.1, 0.1], ambient=[0.25, 0.25, 0.25])
    spec.worldbody.add_light(pos=[3, -2, 2], dir=[-0.8, 0.5, -0.2], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             castshadow=0, diffuse=[0.3, 0.3, 0.3], specular=[0, 0, 0])


class Scene:
    """A compiled scene whose camera and occluders can be moved without recompiling."""

    def __init__(self, model: mujoco.MjModel, camera_id: int, occluder_bodies: list[int]):
        self.model = model
        self.data = mujoco.MjData(model)
        self.camera_id = camera_id
        self.occluder_bodies = occluder_bodies
        mujoco.mj_forward(model, self.data)

    def set_camera(self, position: np.ndarray, forward: np.ndarray | None = None) -> None:
        """Place the camera at `position` looking along `forward` (default: -x, at the human) with world z up."""
        forward = np.asarray(FORWARD if forward is None else forward, dtype=np.float64)
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        mat = np.stack([right, up, -forward], axis=1)  # camera x, y, z axes (MuJoCo looks along -z)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, mat.ravel())
        self.model.cam_pos[self.camera_id] = position
        self.model.cam_quat[self.camera_id] = quat
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def move_occluder(self, index: int, position: np.ndarray, quaternion: np.ndarray) -> None:
        body = self.occluder_bodies[index]
        self.model.body_pos[body] = position
        self.model.body_quat[body] = quaternion
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)


def compile_occluder(occluder: Occluder) -> mujoco.MjModel:
    """A MuJoCo model holding just this occluder (and a light); raises if it does not compile (the pool check)."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_light(pos=[0, -1, 2], dir=[0, 0.45, -0.9])
    for index, part in enumerate(occluder.parts):
        _add_mesh_part(spec, spec.worldbody, f"{occluder.object_id}-{index}", part, GROUP_OCCLUDER)
    return spec.compile()


def build_scene(human: Human, placements: list[Placement], camera: CameraSection, extra_humans: tuple[Human, ...] = ()) -> Scene:
    spec = mujoco.MjSpec()
    spec.stat.extent = EXTENT
    spec.visual.map.znear = camera.near / EXTENT
    spec.visual.map.zfar = camera.far / EXTENT
    spec.visual.global_.offwidth = camera.width
    spec.visual.global_.offheight = camera.height
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    _add_backdrop(spec)
    for index, part in enumerate(human.parts):
        _add_mesh_part(spec, spec.worldbody, f"h{index}", part, GROUP_HUMAN)
    _add_mesh_part(spec, spec.worldbody, "face_mask", human.face_mask, GROUP_FACE_MASK)
    for k, other in enumerate(extra_humans):
        for index, part in enumerate(other.parts):
            _add_mesh_part(spec, spec.worldbody, f"x{k}_{index}", part, GROUP_OCCLUDER)
    names = []
    for k, placement in enumerate(placements):
        body = spec.worldbody.add_body(name=f"occluder{k}", pos=list(placement.position), quat=list(placement.quaternion))
        names.append(f"occluder{k}")
        for index, part in enumerate(placement.occluder.parts):
            _add_mesh_part(spec, body, f"o{k}_{index}", part, GROUP_OCCLUDER, placement.scale)
    spec.worldbody.add_camera(name="drone", pos=[3.0, 0.0, 1.5], xyaxes=[0, 1, 0, 0, 0, 1], fovy=camera.fovy)
    model = spec.compile()
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names]
    return Scene(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "drone"), bodies)


def focal_length(fovy_deg: float, height: int) -> float:
    """The pinhole focal length in pixels of a camera `height` pixels tall with vertical field of view `fovy_deg`."""
    return (height / 2.0) / np.tan(np.radians(fovy_deg) / 2.0)


def project(scene: Scene, point: np.ndarray, fovy_deg: float, width: int, height: int) -> tuple[float, float, float]:
    """Pixel (x, y) and depth (m) of a world point seen by the scene's camera."""
    position = scene.data.cam_xpos[scene.camera_id]
    axes = scene.data.cam_xmat[scene.camera_id].reshape(3, 3)  # columns: camera x, y, z
    rel = axes.T @ (np.asarray(point, dtype=np.float64) - position)
    depth = -rel[2]
    focal = focal_length(fovy_deg, height)
    return width / 2.0 + focal * rel[0] / depth, height / 2.0 - focal * rel[1] / depth, float(depth)
