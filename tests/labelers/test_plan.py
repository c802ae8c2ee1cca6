"""The exact plan: dynamic programming against brute force over every walk, and the `plan` label rule."""

import dataclasses
import itertools

import numpy as np
import pytest

from labelers.engine import label_grids
from labelers.plan import MOVES, best_walks, reachable
from labelers.reference import best_final, reference_plan
from labelers.spec import SpecError, builtin_specs, make_spec

PLAN = builtin_specs()["plan"]


def random_grid(seed: int, rows: int = 6, cols: int = 7, holes: float = 0.25) -> np.ndarray:
    rng = np.random.default_rng(seed)
    grid = rng.uniform(0.3, 1.0, (1, rows, cols))
    grid[rng.uniform(size=grid.shape) < holes] = np.nan
    return grid


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("steps", [0, 1, 2, 3])
def test_reachable_equals_the_best_of_every_walk(seed, steps):
    grid = np.nan_to_num(random_grid(seed))
    values = reachable(grid, steps)
    for y, x in itertools.product(range(grid.shape[1]), range(grid.shape[2])):
        assert values[steps, 0, y, x] == best_final(grid[0].tolist(), y, x, steps)
    # and, since a walk can wait, the best cell within Chebyshev distance `steps`
    y, x = 2, 3
    window = grid[0, max(0, y - steps):y + steps + 1, max(0, x - steps):x + steps + 1]
    assert values[steps, 0, y, x] == window.max()


def test_best_walks_reach_the_optimum_and_move_only_one_cell_per_axis():
    grid = np.nan_to_num(random_grid(7, 9, 9))
    start = np.array([[0, y, x] for y in range(9) for x in range(9)])
    out = best_walks(grid, start, 4)
    final = grid[0, out["gy"][:, -1], out["gx"][:, -1]]
    np.testing.assert_array_equal(final, out["final"])
    np.testing.assert_array_equal(out["final"], reachable(grid, 4)[4][0, start[:, 1], start[:, 2]])
    assert np.abs(np.diff(out["gx"], axis=1)).max() <= 1 and np.abs(np.diff(out["gy"], axis=1)).max() <= 1


def test_the_best_walk_gets_there_soonest_instead_of_waiting():
    grid = np.zeros((1, 1, 8))
    grid[0, 0, 4] = 1.0  # one peak, 4 cells to the right
    out = best_walks(grid, np.array([[0, 0, 0]]), 6)
    assert out["gx"][0].tolist() == [0, 1, 2, 3, 4, 4, 4]


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("changes", [{}, {"margin": 0.0}, {"margin": 0.05}, {"missing": "skip"}, {"smoothing": 1}, {"horizon": 1}])
def test_engine_equals_the_brute_force_reference(seed, changes):
    spec = dataclasses.replace(PLAN, **{"horizon": 3, **changes})
    grid = random_grid(seed)
    as_lists = [[None if np.isnan(v) else float(v) for v in row] for row in grid[0]]
    h, v, mask = label_grids(grid, spec)
    assert (mask[0] == ~np.isnan(grid[0])).all()  # border 0: every detected cell
    for y, x in zip(*np.nonzero(mask[0])):
        rh, rv = reference_plan(as_lists, spec, int(y), int(x))
        assert h[0, y, x].tolist() == np.float32(rh).tolist(), (changes, y, x)
        assert v[0, y, x].tolist() == np.float32(rv).tolist(), (changes, y, x)


def test_labels_point_towards_the_peak_and_stay_on_it():
    grid = np.full((1, 9, 9), 0.5)
    grid[0, 2, 6] = 0.95  # the peak: up-left is lower gy, right is higher gx
    spec = dataclasses.replace(PLAN, smoothing=1)
    h, v, _ = label_grids(grid, spec)
    assert h[0, 5, 3].tolist() == [0, 0, 1] and v[0, 5, 3].tolist() == [1, 0, 0]  # diagonal: right and to lower gy
    assert h[0, 4, 1].tolist() == [0, 0, 1] and v[0, 4, 1].tolist() == [0, 1, 0]  # 5 right, 2 up: up can wait
    assert h[0, 2, 6].tolist() == [0, 1, 0] and v[0, 2, 6].tolist() == [0, 1, 0]  # on the peak: stay
    assert h[0, 2, 1].tolist() == [0, 0, 1] and v[0, 2, 1].tolist() == [0, 1, 0]  # same row: only the h axis moves


def test_near_ties_share_the_label_and_a_flat_grid_stays():
    grid = np.full((1, 7, 9), 0.5)
    grid[0, 3, 0] = grid[0, 3, 8] = 0.9  # two equal peaks, 4 cells left and right of the centre
    h, _, _ = label_grids(grid, dataclasses.replace(PLAN, smoothing=1, horizon=5))
    assert h[0, 3, 4].tolist() == pytest.approx([0.5, 0.0, 0.5])
    flat = label_grids(np.full((1, 7, 9), 0.7), PLAN)
    assert (flat[0] == [0, 1, 0]).all() and (flat[1] == [0, 1, 0]).all()


def test_moves_are_the_replays():
    from training.offline import walks
    from training.policies.moves import MOVES as LIVE

    assert [tuple(m) for m in MOVES] == LIVE and walks.MOVES is MOVES


@pytest.mark.parametrize("changes,needle", [
    ({"horizon": 0}, "horizon = 0 is invalid"),
    ({"horizon": 51}, "horizon = 51 is invalid"),
    ({"margin": -0.1}, "margin = -0.1 is invalid"),
    ({"margin": float("nan")}, "margin = nan is invalid"),
    ({"window": 3}, "key 'window' is not used by rule 'plan'"),
])
def test_bad_plan_specs_name_the_key(changes, needle):
    data = {"name": "plan_x", "rule": "plan", "horizon": 5, "margin": 0.01, **changes}
    with pytest.raises(SpecError, match=needle.replace("(", r"\(")):
        make_spec(data, "plan_x.toml")


def test_plan_keys_are_refused_by_other_rules_and_the_hash_covers_them():
    with pytest.raises(SpecError, match="key 'horizon' is not used by rule 'estimation_correction'"):
        make_spec({"name": "ec_h", "rule": "estimation_correction", "window": 5, "sigma": 1.0, "horizon": 3}, "ec_h.toml")
    assert dataclasses.replace(PLAN, horizon=9).hash != PLAN.hash != dataclasses.replace(PLAN, margin=0.02).hash
    assert builtin_specs()["ec"].hash == "af58a6d5d183725c"  # older specs keep their hash: new keys are left out when unset
