"""Culling draws fewer triangles and keeps the window's pixels (but for rare rasteriser cracks); the skipped
occlusion pass changes no number."""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.config import load_config
from pipelines.sim.culling import ViewRegion
from pipelines.sim.grid import camera_pose, cell_offsets
from tests.conftest import SMOKE


def region(grid_half=(0.1, 0.1), window_half=0.3, depth=2.0):
    return ViewRegion(np.array([0.0, 0.0, 1.6]), depth, grid_half, window_half)


def test_a_triangle_any_cell_sees_is_kept_and_one_no_cell_sees_is_dropped():
    r = region()
    rng = np.random.default_rng(0)
    kept_checked = 0
    for _ in range(500):  # a point on the ray from a random cell through a random window point
        cell = np.array([2.0, *rng.uniform(-0.1, 0.1, 2)]) + [0.0, 0.0, 1.6]
        target = np.array([0.0, *rng.uniform(-0.3, 0.3, 2)]) + [0.0, 0.0, 1.6]
        point = cell + rng.uniform(0.05, 3.0) * (target - cell) / 2.0  # before, at and behind the face plane
        triangle = np.stack([point, point + [0.0, 0.5, 0.0], point + [0.0, 0.0, 0.5]])  # reaches outside too
        assert not r.outside(triangle, np.array([[0, 1, 2]]))[0]
        kept_checked += 1
    assert kept_checked == 500
    feet = np.array([[0.0, -0.1, 0.05], [0.0, 0.1, 0.05], [0.1, 0.0, 0.0]])
    side = np.array([[0.0, 1.0, 1.6], [0.0, 1.2, 1.6], [0.0, 1.1, 1.8]])  # 1 m to the side, in the face plane
    assert r.outside(np.concatenate([feet, side]), np.array([[0, 1, 2], [3, 4, 5]])).all()


def test_a_triangle_crossing_the_region_with_every_corner_outside_is_kept():
    r = region()
    big = np.array([[0.0, -2.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.5]])  # its corners far outside, its middle over the face
    assert not r.outside(big, np.array([[0, 1, 2]]))[0]


@pytest.mark.parametrize("override", ['grid.aim="face"', 'camera.window="full"'])
def test_no_region_where_the_windows_cannot_be_bounded_this_way(override):
    config = load_config(SMOKE, [override])
    assert ViewRegion.for_grid(np.zeros(3), 0.15, config.grid, config.camera) is None


@pytest.fixture(scope="module")
def stager():
    from pipelines.assets.splits import split_assets
    from pipelines.dataset import resolve_inputs
    from pipelines.sim.render import Renderer
    from pipelines.sim.staging import SceneStager

    config = load_config(SMOKE)
    inputs = resolve_inputs(config)
    identity = {h: h for h in inputs.pack.ids}
    pools = split_assets(identity, inputs.object_ids, config.splits, config.dataset.seed)
    renderer = Renderer(config.camera.width, config.camera.height)
    yield config, SceneStager(inputs.resolved.stage_settings(), pools, inputs.resolved.objects(), renderer)
    renderer.close()


def corner_and_centre_cells(config):
    h, v = cell_offsets(config.grid.cols, config.grid.rows, config.grid.spacing)
    return [(h[0], v[0]), (h[-1], v[-1]), (h[0], v[-1]), (0.0, 0.0)]


def test_culled_scene_renders_the_same_window_pixels_with_fewer_triangles(stager):
    from pipelines.face.backends import get_backend
    from pipelines.face.observe import Observer

    config, staging = stager
    renders = {}
    for cull in (False, True):
        staged = staging.stage(12345, "train", cull=cull)
        observer = Observer(staging.renderer, get_backend("dlib"), config.camera, config.face)
        frames = []
        for off_h, off_v in corner_and_centre_cells(config):
            position, forward = camera_pose(staged.human.face_center, config.grid.distance, config.grid.aim, off_h, off_v)
            staged.scene.set_camera(position, forward)
            observer.aim(staged.scene, staged.human)
            frame = staging.renderer.render(depth=True)
            frames.append((frame.origin, frame.rgb.copy(), frame.depth.copy()))
        renders[cull] = (frames, staged.triangles)
    (plain, none), (culled, triangles) = renders[False], renders[True]
    assert none is None
    drawn, total = triangles
    assert 0 < drawn < 0.7 * total  # most of the body lies outside every window
    for (origin_a, rgb_a, depth_a), (origin_b, rgb_b, depth_b) in zip(plain, culled, strict=True):
        assert origin_a == origin_b and rgb_a.shape == rgb_b.shape
        # measured on the default config: 2 of 6,400 cells had one pixel other (a crack between two triangles)
        assert np.count_nonzero((rgb_a != rgb_b).any(axis=-1)) <= 2
        assert np.count_nonzero(depth_a != depth_b) <= 2


def test_culling_is_on_from_1_1_off_in_1_0_and_switching_it_makes_another_version():
    from pipelines.dataset import resolve_inputs

    v1_0 = 'dataset.version="1.0.0"'
    plain, culled = (resolve_inputs(load_config(SMOKE, o)).version_id for o in ([v1_0], [v1_0, "camera.cull=true"]))
    assert load_config(SMOKE, [v1_0]).camera.cull is False and load_config(SMOKE).camera.cull is True
    assert plain != culled and resolve_inputs(load_config(SMOKE, ["camera.cull=false"])).version_id != resolve_inputs(load_config(SMOKE)).version_id


def test_the_skipped_occlusion_pass_gives_what_the_pass_gives(stager, monkeypatch):
    from pipelines.sim.render import Renderer

    config, staging = stager
    staged = staging.stage(777, "train")
    renderer = staging.renderer
    centre = staged.human.face_center
    cells = corner_and_centre_cells(config)
    measured, skipped = {}, []
    check = Renderer._occluders_may_cover
    monkeypatch.setattr(Renderer, "_occluders_may_cover", lambda self, box: skipped.append(not check(self, box)) or not skipped[-1])
    for always in (False, True):
        if always:
            monkeypatch.setattr(Renderer, "_occluders_may_cover", lambda self, box: True)
        values = []
        for off_h, off_v in cells:
            position, forward = camera_pose(centre, config.grid.distance, config.grid.aim, off_h, off_v)
            staged.scene.set_camera(position, forward)
            values.append(renderer.face_occlusion())
        staged.scene.move_occluder(0, np.array([0.0, 3.0, 0.2]), np.array([1.0, 0.0, 0.0, 0.0]))  # far to the side
        staged.scene.set_camera(*camera_pose(centre, config.grid.distance, config.grid.aim, 0.0, 0.0))
        values.append(renderer.face_occlusion())
        staged.scene.move_occluder(0, staged.placed[0].position, staged.placed[0].quaternion)
        measured[always] = values
    monkeypatch.undo()
    assert measured[False] == measured[True]
    assert measured[False][-1][0] == 0.0 and measured[False][-1][1] > 0  # moved away: nothing hidden, the face in view
    assert skipped[-1] and not all(skipped)  # the pass was skipped there, and drawn where the occluder is near the face
