"""Episode bookkeeping without the simulator: start redraws (bound, count, seeds)."""

import pytest

from training.live.episodes import LiveView, redraw_seed, start_with_a_face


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
