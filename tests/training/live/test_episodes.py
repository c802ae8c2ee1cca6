"""Episode bookkeeping without the simulator: start redraws (bound, count, seeds) and where episodes start."""

import numpy as np
import pytest

from pipelines.sim.grid import cell_offsets
from training.live.episodes import LiveView, redraw_seed, start_offset, start_with_a_face


def placements(detected_from_attempt: int | None):
    """A `views(seed)` of scenes that show a face only from the given redraw on (None: never), and the seeds it staged."""
    staged: list[int] = []
    attempts = {redraw_seed(100, a): a for a in range(50)}

    def views(seed):
        staged.append(seed)
        seen = detected_from_attempt is not None and attempts[seed] >= detected_from_attempt
        row = LiveView(0.0, 0.0, (0.0, 0.0, 0.0), 0.0, seen, 0.5 * seen, 0.5 * seen, seen, None)
        return f"scene {seed}", lambda ih, iv: row

    return views, staged


@pytest.mark.parametrize("redraws", [3, 20])
def test_redraws_until_the_start_shows_a_face_and_counts_them(redraws):
    views, staged = placements(detected_from_attempt=3)
    attempt, seed, scene, view = start_with_a_face(views, 100, redraws)
    assert (attempt, seed, scene) == (3, redraw_seed(100, 3), f"scene {redraw_seed(100, 3)}") and view(0, 0).detected
    assert staged == [redraw_seed(100, a) for a in range(4)] and staged[0] == 100


def test_redraws_are_bounded_and_the_last_draw_is_flown():
    views, staged = placements(detected_from_attempt=None)
    attempt, seed, _, view = start_with_a_face(views, 100, 5)
    assert len(staged) == 6 and attempt == 5 and seed == staged[-1] and not view(0, 0).detected


def test_no_redraws_fly_the_first_draw_as_it_is():
    views, staged = placements(detected_from_attempt=3)
    attempt, seed, _, view = start_with_a_face(views, 100, 0)  # `--start any`
    assert staged == [100] and (attempt, seed) == (0, 100) and not view(0, 0).detected


def test_redraw_seeds_are_distinct_and_the_first_is_the_episode_seed():
    seeds = [redraw_seed(7, a) for a in range(10)]
    assert seeds[0] == 7 and len(set(seeds)) == 10


class Grid:
    def __init__(self, cols, rows, spacing=0.02):
        self.cols, self.rows, self.spacing = cols, rows, spacing


@pytest.mark.parametrize("cols,rows", [(20, 20), (21, 19), (4, 5)])
def test_cell_starts_are_the_centre_cells_replay_walks_from(cols, rows):
    """`--start cell` draws one of the recorded centre cells: the ones training.offline.walks.starts('center') uses."""
    grid = Grid(cols, rows)
    offsets_h, offsets_v = cell_offsets(cols, rows, grid.spacing)
    replay = {(round(float(offsets_h[gx]), 9), round(float(offsets_v[gy]), 9)) for gy, gx in
              {(gy, gx) for gy in ((rows - 1) // 2, rows // 2) for gx in ((cols - 1) // 2, cols // 2)}}
    drawn = {tuple(round(v, 9) for v in start_offset("cell", grid, np.random.default_rng(seed))) for seed in range(64)}
    assert drawn == replay and len(replay) == (2 - cols % 2) * (2 - rows % 2)


def test_centre_starts_are_face_aligned_and_draw_nothing():
    for mode in ("center", "any"):
        rng = np.random.default_rng(5)
        assert start_offset(mode, Grid(20, 20), rng) == (0.0, 0.0)
        assert rng.integers(1 << 30) == np.random.default_rng(5).integers(1 << 30)  # the placement's stream is untouched


def test_random_starts_stay_inside_the_grid():
    grid = Grid(20, 10)
    drawn = np.array([start_offset("random", grid, np.random.default_rng(s)) for s in range(200)])
    assert np.all(np.abs(drawn[:, 0]) <= 0.19) and np.all(np.abs(drawn[:, 1]) <= 0.09) and len(np.unique(drawn[:, 0])) == 200
