"""The parallax rule on synthetic depth crops: occluder on one side -> move away from it."""

import numpy as np
import pytest

from training.policies.parallax import ParallaxRule

FACE_MM, OCCLUDER_MM, FAR_MM = 2000, 1300, 30000


def crop(region: tuple[slice, slice] | None = None, h: int = 160, w: int = 128) -> np.ndarray:
    depth = np.full((h, w), FACE_MM, np.uint16)
    depth[:10] = FAR_MM  # background above the head: farther than the face, never an occluder
    if region is not None:
        depth[region] = OCCLUDER_MM
    return depth


@pytest.mark.parametrize("region,expected", [
    ((slice(None), slice(0, 30)), (1, 0)),        # occluder left -> move right
    ((slice(None), slice(100, 128)), (-1, 0)),    # right -> left
    ((slice(0, 40), slice(None)), (0, -1)),       # top (image rows grow down) -> move down
    ((slice(120, 160), slice(None)), (0, 1)),     # bottom -> up
    ((slice(120, 160), slice(0, 40)), (1, 1)),    # bottom left -> right and up
    (None, (0, 0)),                                # no occluder -> stay
])
def test_moves_away_from_the_occluder(region, expected):
    dh, dv = ParallaxRule().moves(crop(region)[None])
    assert (int(dh[0]), int(dv[0])) == expected


def test_a_few_stray_pixels_are_not_an_occluder_and_batches_are_independent():
    stray = crop((slice(50, 52), slice(0, 3)))  # 6 pixels < min_pixels
    left = crop((slice(None), slice(0, 30)))
    dh, dv = ParallaxRule().moves(np.stack([stray, left, crop()]))
    assert dh.tolist() == [0, 1, 0] and dv.tolist() == [0, 0, 0]


def test_face_depth_ignores_a_large_occluder_in_the_centre():
    depth = crop((slice(40, 120), slice(0, 70)))  # covers more than half of the centre box
    rule = ParallaxRule()
    assert rule.face_depth(depth[None] / 1000.0)[0] == pytest.approx(FACE_MM / 1000.0)
    assert int(rule.moves(depth[None])[0][0]) == 1


def test_bad_parameters_and_shapes_are_refused():
    with pytest.raises(ValueError, match="out of range"):
        ParallaxRule(margin_m=0)
    with pytest.raises(ValueError, match=r"\(N, H, W\)"):
        ParallaxRule().moves(crop())


def test_the_millimetre_order_statistic_is_the_metre_one_bit_for_bit():
    rng = np.random.default_rng(3)
    depth = rng.integers(0, 6000, size=(64, 40, 32)).astype(np.uint16)  # 0 and >= 4 m: invalid pixels
    depth[5] = 0  # no valid centre: NaN
    depth[6] = 5000
    rule = ParallaxRule()
    metres = depth.astype(np.float64) / 1000.0
    assert np.array_equal(rule.face_depth(metres, depth), rule.face_depth(metres), equal_nan=True)
    assert np.isnan(rule.face_depth(metres, depth)[[5, 6]]).all()
    assert all(np.array_equal(a, b) for a, b in zip(rule.moves(depth), rule.moves(depth.astype(np.int32))))
