"""Episode bookkeeping without the simulator: start redraws (bound and count)."""

from types import SimpleNamespace

import pytest

from training.live.episodes import EpisodePlan, EpisodeWorker, LiveView, redraw_seed
from training.policies.registry import Stay


def worker(start: str, max_redraws: int, detected_from_attempt: int | None) -> tuple[EpisodeWorker, list[int]]:
    """An EpisodeWorker whose scenes show a face only from the given redraw on (None: never)."""
    w = EpisodeWorker.__new__(EpisodeWorker)
    w.setup = SimpleNamespace(start=start, max_redraws=max_redraws, policies=("stay",), steps=2, media_episodes=0, media_dir=None)
    w.policies = {"stay": Stay()}
    w.stager = SimpleNamespace(scenario=SimpleNamespace(name="indoor"))
    staged_seeds: list[int] = []
    attempts = {redraw_seed(100, a): a for a in range(50)}

    def views(seed):
        staged_seeds.append(seed)
        seen = detected_from_attempt is not None and attempts[seed] >= detected_from_attempt
        row = LiveView(0.0, 0.0, (0.0, 0.0, 0.0), 0.0, seen, 0.5 * seen, 0.5 * seen, seen, None)
        return SimpleNamespace(human=SimpleNamespace(human_id=3)), lambda ih, iv: row

    w.views = views
    return w, staged_seeds


@pytest.mark.parametrize("start", ["center", "random"])
def test_redraws_until_the_start_shows_a_face_and_counts_them(start):
    w, staged = worker(start, max_redraws=20, detected_from_attempt=3)
    rows = w.run(EpisodePlan(0, 100))
    assert len(staged) == 4 and staged[0] == 100
    assert {r["start_redraws"] for r in rows} == {3} and {r["seed"] for r in rows} == {redraw_seed(100, 3)}
    assert not rows[0]["face_lost"]


def test_redraws_are_bounded_and_the_last_draw_is_flown():
    w, staged = worker("center", max_redraws=5, detected_from_attempt=None)
    rows = w.run(EpisodePlan(0, 100))
    assert len(staged) == 6
    assert {r["start_redraws"] for r in rows} == {5} and rows[0]["face_lost"]


def test_start_any_never_redraws():
    w, staged = worker("any", max_redraws=20, detected_from_attempt=3)
    rows = w.run(EpisodePlan(0, 100))
    assert staged == [100] and {r["start_redraws"] for r in rows} == {0} and rows[0]["face_lost"]


def test_redraw_seeds_are_distinct_and_the_first_is_the_episode_seed():
    seeds = [redraw_seed(7, a) for a in range(10)]
    assert seeds[0] == 7 and len(set(seeds)) == 10


def test_episode_rows_hold_exactly_the_columns_of_the_episodes_table():
    from schemas.tables import EPISODES

    w, _ = worker("center", max_redraws=2, detected_from_attempt=0)
    rows = w.run(EpisodePlan(0, 100))
    assert all(set(row) == set(EPISODES.names) for row in rows), sorted(set(rows[0]) ^ set(EPISODES.names))
