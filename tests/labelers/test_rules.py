"""Hand-computed examples of every formula (docs/method.md §3)."""

import math

import numpy as np
import pytest

from labelers.rules import RULES, correction, normal_cdf, normal_pdf, smooth
from labelers.spec import make_spec

NAN = math.nan
NEG, NONE, POS = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]


def run(rule, series, **params):
    spec = make_spec({"name": "t", "rule": rule, **params}, "test")
    return RULES[rule](np.array([series], dtype=float), spec)[0]


def test_smoothing_averages_available_neighbours_at_edges_and_holes():
    out = smooth(np.array([[1.0, NAN, 3.0, NAN, NAN, 6.0]]), 3)[0]
    assert out[:5].tolist() == [1.0, 2.0, 3.0, 3.0, 6.0] and out[5] == 6.0
    assert np.isnan(smooth(np.array([[NAN, NAN, NAN]]), 3)[0]).all()
    assert smooth(np.array([[1.0, 2.0, 4.0]]), 1)[0].tolist() == [1.0, 2.0, 4.0]


def test_derivative_slope_thresholds_inclusive():
    t = 0.03125  # exactly representable, so the boundary is tested exactly
    labels = run("derivative", [0.25, 0.25 + t, 0.25, 0.25 + 2 * t, NAN], threshold=t)
    assert labels[0].tolist() == NONE  # no previous cell
    assert labels[1].tolist() == NONE  # |d| == t -> none
    assert labels[2].tolist() == NONE  # d == -t -> none
    assert labels[3].tolist() == POS  # d = 2t
    assert labels[4].tolist() == NONE  # missing -> none
    assert run("derivative", [0.5, 0.4], threshold=t)[1].tolist() == NEG


def test_integral_ratio_by_hand():
    # window 3 around i = 3: before = trapz(1,1,1,1) = 3, after = trapz(1,2,2,2) = 5.5
    labels = run("integral_ratio", [1, 1, 1, 1, 2, 2, 2], window=3, threshold=0.15)
    assert labels[3].tolist() == POS  # IR = 1.83
    labels = run("integral_ratio", [2, 2, 2, 2, 1, 1, 1], window=3, threshold=0.15)
    assert labels[3].tolist() == NEG  # IR = 4.5 / 6 = 0.75


def test_integral_ratio_boundary_zero_areas_and_missing():
    # window 1: before = (s0 + s1)/2 = 4, after = (s1 + s2)/2 = 5 -> IR = 1.25 exactly
    assert run("integral_ratio", [4, 4, 6], window=1, threshold=0.25)[1].tolist() == NONE
    assert run("integral_ratio", [4, 4, 6.5], window=1, threshold=0.25)[1].tolist() == POS
    assert run("integral_ratio", [0, 0, 0], window=1, threshold=0.15)[1].tolist() == NONE  # both 0 -> IR = 1
    assert run("integral_ratio", [0, 0, 1], window=1, threshold=0.15)[1].tolist() == POS  # before 0 -> inf
    # a missing value counts as 0 in the areas: before = (0 + 1)/2, after = (1 + 1)/2
    assert run("integral_ratio", [NAN, 1, 1], window=1, threshold=0.15, smoothing=1)[1].tolist() == POS


def g(k, sigma=5 / 3):
    return normal_pdf(k / sigma) / sigma


def test_symmetric_sampling_shrinks_both_sides_at_the_edge():
    s = [0.2, 0.4, 0.5, 0.9, 0.9, 0.9, 0.9]
    sigma = 5 / 3
    # i = 2: w = min(5, 2, 4) = 2 on both sides
    before = (g(-2) * 0.2 + g(-1) * 0.4) / 2 + (g(-1) * 0.4 + g(0) * 0.5) / 2
    after = (g(0) * 0.5 + g(1) * 0.9) / 2 + (g(1) * 0.9 + g(2) * 0.9) / 2
    label = run("symmetric", s, window=5, sigma=sigma, smoothing=1)[2]
    assert label.tolist() == pytest.approx([before / (before + after), 0.0, after / (before + after)], abs=1e-12)


def test_estimation_correction_scales_only_the_short_side():
    s = [0.2, 0.4, 0.5, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9]
    sigma = 5 / 3
    # i = 2: before has 2 steps (cut short), after has the full 5
    before = (g(-2) * 0.2 + g(-1) * 0.4) / 2 + (g(-1) * 0.4 + g(0) * 0.5) / 2
    before *= 0.5 / (0.5 - normal_cdf(-2 / sigma))
    after = (g(0) * 0.5 + g(1) * 0.9) / 2 + sum((g(k) * 0.9 + g(k + 1) * 0.9) / 2 for k in range(1, 5))
    label = run("estimation_correction", s, window=5, sigma=sigma, smoothing=1)[2]
    assert label.tolist() == pytest.approx([before / (before + after), 0.0, after / (before + after)], abs=1e-12)
    assert correction(5, 5, sigma) == 1.0 and correction(2, 5, sigma) > 1.0


def test_soft_none_threshold_and_all_zero_windows():
    flat = [0.5, 0.5, 0.5, 0.5, 0.5]
    assert run("symmetric", flat, window=2, sigma=1.0, none_threshold=0.01)[2].tolist() == NONE
    tilted = run("symmetric", [0.4, 0.45, 0.5, 0.55, 0.6], window=2, sigma=1.0, none_threshold=0.0, smoothing=1)[2]
    assert tilted[2] > tilted[0] and tilted[1] == 0.0
    zero = run("estimation_correction", [0.0] * 5, window=2, sigma=1.0)[2]
    assert zero.tolist() == NONE


def test_missing_policy_zero_versus_skip():
    from labelers.engine import label_grids

    grid = np.full((1, 7, 7), 0.8)
    grid[0, :, 4] = NAN  # undetected column right of the centre
    skip = make_spec({"name": "a", "rule": "derivative", "threshold": 0.02}, "t")
    zero = make_spec({"name": "b", "rule": "derivative", "threshold": 0.02, "missing": "zero"}, "t")
    h_skip, _, _ = label_grids(grid, skip)
    h_zero, _, _ = label_grids(grid, zero)
    # at gx = 3 the smoothed value averages (0.8, 0.8) under skip, (0.8, 0.8, 0) under zero
    assert h_skip[0, 3, 3].tolist() == NONE
    assert h_zero[0, 3, 3].tolist() == NEG


def test_label_undetected_labels_undetected_cells_toward_the_detected_ones():
    from labelers.engine import label_grids

    grid = np.full((1, 9, 9), 0.8)
    grid[0, :, 5:] = NAN  # the right side of the grid sees no face
    spec = make_spec({"name": "lost", "rule": "derivative", "threshold": 0.02, "missing": "zero", "label_undetected": True}, "t")
    plain = make_spec({"name": "plain", "rule": "derivative", "threshold": 0.02, "missing": "zero"}, "t")
    h, _, mask = label_grids(grid, spec)
    _, _, plain_mask = label_grids(grid, plain)
    assert mask[0, 4, 5] and not plain_mask[0, 4, 5]  # an undetected interior cell gets a label only when asked
    assert h[0, 4, 5].tolist() == NEG  # it points left, back toward the detected cells
    assert (mask & ~np.isnan(grid)).sum() == plain_mask.sum()  # detected cells are labelled either way
