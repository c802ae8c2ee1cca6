"""Data version 1.1's faster paths measure what 1.0's do: occlusion from one pass against the colour depth, the
detector's pyramid cut to the levels the geometry allows, landmarks from the detection window."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.config import load_config
from pipelines.sim.grid import camera_pose, cell_offsets
from tests.conftest import SMOKE

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def rig():
    """(config, stager, observer) of the smoke config at 1.1, sharing one GL context."""
    from pipelines.assets.splits import split_assets
    from pipelines.dataset import resolve_inputs
    from pipelines.sweep import camera_rig

    config = load_config(SMOKE)
    inputs = resolve_inputs(config)
    pools = split_assets({h: h for h in inputs.pack.ids}, inputs.object_ids, config.splits, config.dataset.seed)
    stager, observer = camera_rig(inputs.resolved, pools)
    yield config, stager, observer
    stager.renderer.close()


def views(config, stager, seeds=(3, 11, 29)):
    """(scene, human, camera position) over a 5x5 subgrid of a few scenes."""
    h, v = cell_offsets(config.grid.cols, config.grid.rows, config.grid.spacing)
    for seed in seeds:
        staged = stager.stage(seed, "train", cull=config.camera.cull)
        for off_h in np.linspace(h[0], h[-1], 5):
            for off_v in np.linspace(v[0], v[-1], 5):
                staged.scene.set_camera(*camera_pose(staged.human.face_center, config.grid.distance, config.grid.aim, off_h, off_v))
                yield staged.scene, staged.human


def test_one_pass_against_the_colour_depth_measures_the_two_passes_occlusion(rig):
    from pipelines.face.observe import MASK_SCALE

    config, stager, observer = rig
    renderer = stager.renderer
    differences, pixels, occluded = [], [], 0
    for scene, human in views(config, stager):
        observer.aim(scene, human)
        frame = renderer.render(depth=True)
        box = observer.box(scene, human, MASK_SCALE)[0]
        one = renderer.face_occlusion(box, frame)
        two = renderer.face_occlusion(box)
        differences.append(abs(one[0] - two[0]))
        pixels.append(one[1] == two[1])
        occluded += two[0] > 0.05
    assert all(pixels)  # the mask alone is drawn the same way by both
    assert occluded >= 10  # the sample holds occluded faces
    assert max(differences) <= 0.01 and np.percentile(differences, 99) <= 0.005


def test_a_frame_that_does_not_hold_the_mask_window_falls_back_to_the_passes(rig):
    from pipelines.face.observe import MASK_SCALE
    from pipelines.sim.render import Frame

    config, stager, observer = rig
    renderer = stager.renderer
    scene, human = next(views(config, stager, seeds=(3,)))
    observer.aim(scene, human)
    frame = renderer.render(depth=True)
    box = observer.box(scene, human, MASK_SCALE)[0]
    elsewhere = Frame(frame.rgb[:8, :8], frame.depth[:8, :8], origin=(0, 0))  # a colour render that misses the face
    assert renderer.face_occlusion(box, elsewhere) == renderer.face_occlusion(box)


def test_the_pyramid_levels_hold_the_face_sizes_the_detector_boxes_have():
    from pipelines.face.backends import BOX_RANGE, DETECTOR_BOX, PYRAMID_STEP, pyramid_levels

    for height in (40.0, 60.0, 96.0, 140.0, 300.0):
        first, count = pyramid_levels(height)
        holds = [BOX_RANGE[0] * height <= DETECTOR_BOX * PYRAMID_STEP ** k <= BOX_RANGE[1] * height for k in range(24)]
        if any(holds):  # exactly the levels whose box lies in the measured range
            assert [k for k, ok in enumerate(holds) if ok] == list(range(first, first + count))
        else:  # a face between two levels' boxes: the nearer level
            assert count == 1
    assert pyramid_levels(96.0) == (0, 3)  # the default grid's faces: 72, 86 and 104 px boxes
    assert pyramid_levels(300.0)[0] > 0  # a near face skips the fine levels


def test_the_capped_detector_finds_what_the_full_pyramid_finds_on_its_levels(rig):
    import dlib

    from pipelines.face.backends import capped_detector

    config, stager, observer = rig
    full, capped = dlib.get_frontal_face_detector(), capped_detector(3)
    found = 0
    for scene, human in views(config, stager, seeds=(3, 11)):
        roi, _ = observer.aim(scene, human)
        frame = stager.renderer.render(depth=False)
        x0, y0, x1, y1 = frame.local(roi)
        image = np.ascontiguousarray(frame.rgb[y0:y1, x0:x1])
        boxes = lambda detector: sorted((r.left(), r.top(), r.right(), r.bottom()) for r in detector.run(image, 0, 0.0)[0])  # noqa: E731
        small = [b for b in boxes(full) if b[2] - b[0] < 110]  # the boxes of levels 0-2 (72, 86, 104 px)
        assert boxes(capped) == small
        found += len(small)
    assert found >= 10


def test_geometry_detection_keeps_the_faces_and_their_landmarks(rig):
    from pipelines.face.backends import get_backend

    config, stager, observer = rig
    every, cut = get_backend("dlib", pyramid="all"), get_backend("dlib", pyramid="geometry")
    same = both = 0
    for scene, human in views(config, stager):
        roi, (cx, cy) = observer.aim(scene, human)
        frame = stager.renderer.render(depth=False)
        local, expected = frame.local(roi), (cx - frame.origin[0], cy - frame.origin[1])
        a = every.detect(frame.rgb, roi=local, expected=expected)
        b = cut.detect(frame.rgb, roi=local, expected=expected, face_height=observer.face_height(scene, human))
        assert (a is None) == (b is None)
        if a is not None:
            both += 1
            same += a.box == b.box and np.abs(a.landmarks - b.landmarks).max() <= 1
    assert both >= 20 and same >= 0.95 * both


def test_a_near_face_is_found_through_the_levels_taken_down_by_dlib_s_own_pyramid(rig):
    import cv2

    from pipelines.face.backends import get_backend, pyramid_levels

    config, stager, observer = rig
    every, cut = get_backend("dlib", pyramid="all"), get_backend("dlib", pyramid="geometry")
    checked = 0
    for scene, human in views(config, stager, seeds=(3, 11)):
        roi, _ = observer.aim(scene, human)
        frame = stager.renderer.render(depth=False)
        x0, y0, x1, y1 = frame.local(roi)
        near = np.ascontiguousarray(cv2.resize(frame.rgb[y0:y1, x0:x1], None, fx=2.0, fy=2.0))  # the face at half the distance
        height = 2 * observer.face_height(scene, human)
        a, b = every.detect(near, face_height=height), cut.detect(near, face_height=height)
        if a is None:
            continue
        assert pyramid_levels(height)[0] > 0 and b is not None  # the fine levels are skipped, the face still found
        assert b.confidence == pytest.approx(a.confidence, abs=1e-9)  # the same window of the same level fired
        width = a.box[2] - a.box[0]
        assert np.abs(np.subtract(a.box, b.box)).max() <= 2 and np.abs(a.landmarks - b.landmarks).max() <= 0.02 * width
        checked += 1
    assert checked >= 5
