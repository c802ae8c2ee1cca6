"""Properties of the label engine (hypothesis), and agreement with the per-cell oracle."""

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from labelers.engine import label_grids
from labelers.reference import labelled, reference_labels
from labelers.spec import builtin_specs

SPECS = builtin_specs()
HARD = ("ds", "ir")
SOFT = ("ss", "ec")
NONE = [0.0, 1.0, 0.0]


def grids(min_side=7, max_side=14, holes=True):
    @st.composite
    def build(draw):
        rows = draw(st.integers(min_side, max_side))
        cols = draw(st.integers(min_side, max_side))
        seed = draw(st.integers(0, 2**32 - 1))
        rng = np.random.default_rng(seed)
        grid = rng.uniform(0.3, 1.0, size=(1, rows, cols))
        if holes:
            grid[rng.uniform(size=grid.shape) < draw(st.floats(0.0, 0.4))] = np.nan
        return grid
    return build()


@settings(max_examples=25, deadline=None)
@given(level=st.floats(0.05, 1.0), rows=st.integers(7, 12), cols=st.integers(7, 12))
def test_constant_grid_gives_none(level, rows, cols):
    grid = np.full((1, rows, cols), level)
    for name in HARD:
        h, v, mask = label_grids(grid, SPECS[name])
        assert (h[mask] == NONE).all() and (v[mask] == NONE).all()
    for name in SOFT:
        # equal outer probabilities up to the trapezoid/Gaussian discretisation; with any
        # none threshold above it (here 0.05) a constant grid is "none" everywhere
        h, v, mask = label_grids(grid, dataclasses.replace(SPECS[name], none_threshold=0.05))
        assert (h[mask] == NONE).all() and (v[mask] == NONE).all()
    h, _, mask = label_grids(grid, SPECS["ss"])
    np.testing.assert_allclose(h[mask][:, 0], h[mask][:, 2], atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(start=st.floats(0.0, 0.04), step=st.floats(0.048, 0.05), rows=st.integers(7, 10))
def test_increasing_ramp_is_positive_for_hard_methods(start, step, rows):
    cols = 20
    grid = np.broadcast_to(start + step * np.arange(cols), (1, rows, cols)).copy()
    for name in HARD:
        h, v, mask = label_grids(grid, SPECS[name])
        assert (h[mask] == [0.0, 0.0, 1.0]).all(), name
        assert (v[mask] == NONE).all(), name  # constant along columns


@settings(max_examples=30, deadline=None)
@given(grid=grids())
def test_vertical_labels_equal_horizontal_labels_of_the_transpose(grid):
    for spec in SPECS.values():
        _, v, mask = label_grids(grid, spec)
        h_t, _, mask_t = label_grids(grid.transpose(0, 2, 1).copy(), spec)
        np.testing.assert_array_equal(v, h_t.transpose(0, 2, 1, 3))
        np.testing.assert_array_equal(mask, mask_t.transpose(0, 2, 1))


@settings(max_examples=30, deadline=None)
@given(grid=grids())
def test_mirroring_swaps_negative_and_positive(grid):
    mirrored = grid[:, :, ::-1].copy()
    for name in SOFT:
        h, _, mask = label_grids(grid, SPECS[name])
        hm, _, mask_m = label_grids(mirrored, SPECS[name])
        np.testing.assert_array_equal(mask, mask_m[:, :, ::-1])
        np.testing.assert_allclose(hm[:, :, ::-1][mask], h[mask][:, ::-1], atol=1e-6)
    # ds uses the backward difference (as the reference code): mirrored, cell i sees the
    # negated difference between i + 1 and i, i.e. the swapped label of cell i + 1
    h, _, mask = label_grids(grid, SPECS["ds"])
    hm, _, _ = label_grids(mirrored, SPECS["ds"])
    hm = hm[:, :, ::-1]
    both = mask[:, :, :-1] & mask[:, :, 1:]
    np.testing.assert_array_equal(hm[:, :, :-1][both], h[:, :, 1:][both][:, ::-1])
    # ir thresholds |IR - 1| <= t, which is not symmetric under IR -> 1/IR: mirroring never
    # keeps a direction, and swaps it wherever IR is clearly outside the band
    h, _, mask = label_grids(grid, SPECS["ir"])
    hm, _, _ = label_grids(mirrored, SPECS["ir"])
    hm = hm[:, :, ::-1][mask]
    h = h[mask]
    moved = h[:, 1] == 0
    assert not ((hm == h) & moved[:, None]).all(axis=1).any()


@settings(max_examples=30, deadline=None)
@given(grid=grids())
def test_soft_labels_are_distributions(grid):
    for name in SOFT:
        h, v, mask = label_grids(grid, SPECS[name])
        for labels in (h[mask], v[mask]):
            assert (labels >= 0).all()
            np.testing.assert_allclose(labels.sum(axis=1), 1.0, atol=1e-6)


@settings(max_examples=15, deadline=None)
@given(grid=grids(min_side=7, max_side=12))
def test_engine_agrees_exactly_with_the_per_cell_oracle(grid):
    as_lists = [[None if np.isnan(x) else float(x) for x in row] for row in grid[0]]
    for spec in [s for s in SPECS.values() if s.rule != "plan"] + [dataclasses.replace(SPECS["ec"], missing="zero", none_threshold=0.1),
                                        dataclasses.replace(SPECS["ir"], missing="zero", border=1)]:
        h, v, mask = label_grids(grid, spec)
        for gy in range(grid.shape[1]):
            for gx in range(grid.shape[2]):
                assert mask[0, gy, gx] == labelled(as_lists, spec, gy, gx)
                if mask[0, gy, gx]:
                    rh, rv = reference_labels(as_lists, spec, gy, gx)
                    assert h[0, gy, gx].tolist() == np.float32(rh).tolist(), (spec.name, gy, gx)
                    assert v[0, gy, gx].tolist() == np.float32(rv).tolist(), (spec.name, gy, gx)
