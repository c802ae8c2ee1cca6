"""The sweep's crop encoder (OpenCV) against the PIL encoder it replaced: equal depth, near-equal face."""

import io

import cv2
import numpy as np
import pytest
from PIL import Image

from pipelines.config import FaceSection
from pipelines.face.backends import Detection
from pipelines.face.observe import View, crop_arrays, crop_box, crop_resize, encode_crops
from pipelines.sim.render import Frame
from schemas.samples import decode_depth, decode_face


def view(box, origin=(0, 0), seed=0) -> View:
    rng = np.random.default_rng(seed)
    rgb = cv2.GaussianBlur(rng.integers(0, 256, (240, 240, 3), dtype=np.uint8), (0, 0), 2)
    depth = rng.uniform(0.5, 3.0, (240, 240)).astype(np.float32)
    return View(Frame(rgb, depth, origin), Detection(box, 1.0, np.zeros((5, 2), np.float32)), None, 0.0, 0)


def pil_crops(v: View, face: FaceSection) -> tuple[np.ndarray, np.ndarray]:
    """What the sweep wrote before (PIL crop + bilinear / nearest resize), as arrays before encoding."""
    region = v.frame.local(tuple(int(round(c)) for c in crop_box(v.detection.box, face.crop_margin, face.crop_height, face.crop_width)))
    size = (face.crop_width, face.crop_height)
    rgb = np.asarray(Image.fromarray(v.frame.rgb).crop(region).resize(size, Image.BILINEAR))
    depth = np.asarray(Image.fromarray(v.frame.depth, mode="F").crop(region).resize(size, Image.NEAREST))
    return rgb, np.clip(depth * 1000.0, 0, 65535).astype(np.uint16)


@pytest.mark.parametrize("box", [(60, 60, 150, 150), (80, 90, 140, 160), (100, 100, 230, 230)],
                         ids=["shrink", "grow", "past the edge"])
def test_depth_is_pil_s_exactly_and_the_face_within_3_grey_levels(box):
    face = FaceSection()
    v = view(box, origin=(10, 5))
    rgb, depth = crop_arrays(v, face)
    rgb_before, depth_before = pil_crops(v, face)
    np.testing.assert_array_equal(depth, depth_before)
    difference = np.abs(rgb.astype(int) - rgb_before)
    assert difference.mean() < 0.5
    difference = difference.max(axis=2)
    # every pixel within 3 grey levels, except along the frame's edge where a crop runs past it
    # (the two filters blend the zero fill differently there): within 2 output pixels of that edge
    x0, y0, x1, y1 = v.frame.local(tuple(int(round(c)) for c in crop_box(box, face.crop_margin, face.crop_height, face.crop_width)))
    edge_col = (v.frame.rgb.shape[1] - x0) * face.crop_width / (x1 - x0)
    edge_row = (v.frame.rgb.shape[0] - y0) * face.crop_height / (y1 - y0)
    rows, cols = np.nonzero(difference > 3)
    assert ((np.abs(cols - edge_col) <= 2) | (np.abs(rows - edge_row) <= 2)).all()
    jpg, png = encode_crops(v, face)
    np.testing.assert_array_equal(decode_depth(png), depth)
    pil_jpeg = io.BytesIO()
    Image.fromarray(rgb).save(pil_jpeg, format="JPEG", quality=face.jpeg_quality)
    assert jpg == pil_jpeg.getvalue()  # the same JPEG bytes PIL writes for the same pixels
    assert decode_face(jpg).shape == (face.crop_height, face.crop_width, 3)


def test_crop_resize_fills_outside_the_image_with_zeros_as_pil_does():
    image = np.full((10, 10), 7, np.uint16)
    out = crop_resize(image, (-5, -5, 5, 5), (10, 10), cv2.INTER_NEAREST_EXACT)
    expected = np.asarray(Image.fromarray(image).crop((-5, -5, 5, 5)))
    np.testing.assert_array_equal(out, expected)
    assert out[:5, :5].max() == 0 and (out[5:, 5:] == 7).all()


def test_a_fully_covered_face_is_not_detected_and_is_cropped_where_it_projects(smoke_config):
    import trimesh

    from pipelines.assets.occluder import make_occluder
    from pipelines.face.backends import backend_for
    from pipelines.face.observe import Observer, projected_crops
    from pipelines.resolved import resolve_humans
    from pipelines.sim.grid import camera_position
    from pipelines.sim.render import Renderer
    from pipelines.sim.scene import Placement, build_scene

    config = smoke_config
    pack = resolve_humans(config)
    human = pack.load(pack.ids[0])
    box = trimesh.creation.box((0.4, 0.4, 0.4))
    wall = make_occluder("test-wall", "box", "test", "MIT", "test", 0.4, [(box.vertices, box.faces, (0.2, 0.4, 0.8, 1.0))])
    near = human.face_center + np.array([0.6, 0.0, 0.0])  # between the face and the drone (which looks along -x)
    scene = build_scene(human, [Placement(wall, near, np.array([1.0, 0, 0, 0]), 1.0)], config.camera)
    renderer = Renderer(config.camera.width, config.camera.height)
    try:
        renderer.bind(scene)
        scene.set_camera(camera_position(human.face_center, config.grid.distance, 0.0, 0.0))
        observer = Observer(renderer, backend_for(config.face), config.camera, config.face)
        view = observer.look(scene, human, depth_always=True)
        crops = projected_crops(observer, scene, human, view, config.face)
    finally:
        renderer.close()
    assert view.detection is None and view.occlusion > 0.99
    face, depth = decode_face(crops[0]), decode_depth(crops[1])
    assert face.shape == (config.face.crop_height, config.face.crop_width, 3)
    # the crop shows the wall: about 0.6 m nearer than the face (1.4 m from the drone instead of 2.0)
    assert np.median(depth) == pytest.approx(1000 * (config.grid.distance - 0.6 - 0.2), abs=60)
    blue = face[..., 2].astype(int) - face[..., 0]
    assert (blue > 50).mean() > 0.95  # the wall's blue fills the crop: no skin in view


def test_fast_png_writes_the_same_depth_pixels_and_face_bytes_at_its_own_zlib_level():
    from schemas.samples import FAST_PNG_COMPRESSION, PNG_COMPRESSION, encode_depth

    v = view((60, 60, 150, 150))
    yy, xx = np.mgrid[0:240, 0:240]
    v.frame.depth[:] = (1.5 + 0.002 * xx + 0.001 * yy + 0.4 * (xx > 120)).astype(np.float32)  # smooth, with an occluder edge
    plain, fast = encode_crops(v, FaceSection(fast_png=False)), encode_crops(v, FaceSection(fast_png=True))
    depth = crop_arrays(v, FaceSection())[1]
    assert fast[0] == plain[0] and fast[1] != plain[1]
    assert plain[1] == encode_depth(depth, PNG_COMPRESSION) and fast[1] == encode_depth(depth, FAST_PNG_COMPRESSION)
    np.testing.assert_array_equal(decode_depth(fast[1]), decode_depth(plain[1]))
