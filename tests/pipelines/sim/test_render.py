"""Rendering facts the sweep relies on: metric depth, near clipping, face occlusion."""

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from pipelines.config import CameraSection, load_config
from pipelines.sim.render import Renderer
from pipelines.sim.scene import Placement, build_scene, project

CAMERA = CameraSection(width=320, height=240)


def box_occluder(size):
    mesh = trimesh.creation.box([size] * 3)
    part = SimpleNamespace(vert=np.asarray(mesh.vertices, np.float32), face=np.asarray(mesh.faces, np.int32), rgba=(0.8, 0.1, 0.1, 1))
    return SimpleNamespace(object_id="test-box", parts=(part,), size_m=size)


@pytest.fixture(scope="module")
def human():
    from pipelines.resolved import resolve_humans

    return resolve_humans(load_config("configs/smoke.toml")).load(1)


@pytest.fixture(scope="module")
def renderer():
    r = Renderer(CAMERA.width, CAMERA.height)
    yield r
    r.close()


def scene_with_box(human, offset, size=0.3):
    placement = Placement(box_occluder(size), human.face_center + np.asarray(offset), np.array([1.0, 0, 0, 0]), 1.0)
    return build_scene(human, [placement], CAMERA)


def test_depth_is_metric(human, renderer):
    scene = scene_with_box(human, [1.0, 0, 0], size=0.3)
    renderer.bind(scene)
    scene.set_camera(human.face_center + np.array([2.0, 0, 0]))
    frame = renderer.render()
    # the box's front face is 2.0 - 1.0 - 0.15 = 0.85 m from the camera
    assert frame.depth[120, 160] == pytest.approx(0.85, abs=0.01)
    assert frame.rgb.shape == (240, 320, 3) and frame.rgb.dtype == np.uint8


def test_close_occluders_are_not_clipped_by_the_near_plane(human, renderer):
    # a box 12 cm in front of the camera: MuJoCo's default near plane (1% of extent) would slice it
    scene = scene_with_box(human, [2.0 - 0.15, 0, 0], size=0.06)
    renderer.bind(scene)
    scene.set_camera(human.face_center + np.array([2.0, 0, 0]))
    frame = renderer.render()
    assert frame.depth[120, 160] == pytest.approx(0.12, abs=0.01)


def test_face_occlusion_follows_the_occluder(human, renderer):
    scene = scene_with_box(human, [1.0, 0, 0], size=0.3)
    renderer.bind(scene)
    scene.set_camera(human.face_center + np.array([2.0, 0, 0]))
    hidden, pixels = renderer.face_occlusion()
    assert hidden > 0.95 and pixels > 500
    scene.move_occluder(0, human.face_center + np.array([1.0, 1.0, 0]), np.array([1.0, 0, 0, 0]))
    hidden, pixels_clear = renderer.face_occlusion()
    assert hidden == 0.0 and pixels_clear == pixels


def test_projection_matches_the_image_axes(human, renderer):
    scene = scene_with_box(human, [1.0, 5.0, 0])
    renderer.bind(scene)
    scene.set_camera(human.face_center + np.array([2.0, 0, 0]))
    cx, cy, depth = project(scene, human.face_center, CAMERA.fovy, CAMERA.width, CAMERA.height)
    assert (cx, cy) == pytest.approx((160, 120), abs=0.5) and depth == pytest.approx(2.0)
    x_right, _, _ = project(scene, human.face_center + [0, 0.05, 0], CAMERA.fovy, CAMERA.width, CAMERA.height)
    _, y_up, _ = project(scene, human.face_center + [0, 0, 0.05], CAMERA.fovy, CAMERA.width, CAMERA.height)
    assert x_right > cx and y_up < cy  # +y world is image right, +z world is image up


def test_torchvision_can_be_imported_after_a_gl_context():
    """Mesa's LLVM and triton's clash unless triton loads first; the renderer sees to that."""
    import subprocess
    import sys

    code = "from pipelines.sim.render import Renderer\nr = Renderer(64, 48)\nimport torchvision.models\nprint('ok')"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-2000:]
