"""Paired bootstrap comparisons: the interval, its seed, groups, and the tables that print it."""

import numpy as np
import pytest

from core.stats import interval_text, paired_difference, paired_markdown, paired_rows


def test_interval_holds_the_mean_and_is_reproducible_from_its_seed():
    rng = np.random.default_rng(0)
    a = rng.normal(0.8, 0.1, 300)
    b = a - 0.01 + rng.normal(0, 0.02, 300)  # a beats b by 1 point, with noise
    d = paired_difference(a, b, seed=3)
    assert d["mean"] == pytest.approx(np.mean(a - b)) and d["low"] < d["mean"] < d["high"]
    assert d["low"] > 0  # 300 paired episodes resolve 1 point against 2 points of noise
    assert paired_difference(a, b, seed=3) == d and paired_difference(a, b, seed=4) != d
    assert (d["n"], d["groups"], d["resamples"], d["seed"]) == (300, 300, 10_000, 3)


def test_pairing_is_what_resolves_a_small_difference():
    rng = np.random.default_rng(1)
    episode = rng.normal(0.75, 0.1, 300)  # episodes differ a lot; the policies by 0.5 points on each
    a, b = episode + 0.005 + rng.normal(0, 0.01, 300), episode
    paired = paired_difference(a, b)
    unpaired = paired_difference(a, rng.permutation(b))  # the same scores, the pairing lost
    assert paired["low"] > 0 and unpaired["low"] < 0 < unpaired["high"]


def test_groups_resample_whole_scenes_and_widen_the_interval():
    rng = np.random.default_rng(2)
    scene = np.repeat(np.arange(20), 50)
    shift = rng.normal(0, 0.05, 20)[scene]  # walks of one scene move together
    a, b = 0.8 + shift + rng.normal(0, 0.01, 1000), np.full(1000, 0.8)
    by_walk, by_scene = paired_difference(a, b), paired_difference(a, b, groups=scene)
    assert by_scene["groups"] == 20 and by_scene["mean"] == pytest.approx(by_walk["mean"])
    assert by_scene["high"] - by_scene["low"] > 3 * (by_walk["high"] - by_walk["low"])


def test_a_constant_difference_has_no_width_and_bad_input_is_refused():
    d = paired_difference(np.full(10, 0.9), np.full(10, 0.8))
    assert d["low"] == pytest.approx(0.1) and d["high"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="equal-length"):
        paired_difference(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="non-empty"):
        paired_difference(np.ones(0), np.ones(0))


def test_rows_compare_each_policy_with_the_references_that_flew():
    finals = {"model": np.array([0.9, 0.8, 0.85]), "stay": np.array([0.7, 0.7, 0.8]), "oracle": np.array([0.95, 0.9, 0.9])}
    rows = paired_rows(finals)
    assert set(rows["model"]) == {"stay", "oracle"} and "stay" not in rows["stay"]  # no parallax flew; nothing against itself
    assert rows["model"]["stay"]["mean"] == pytest.approx(np.mean([0.2, 0.1, 0.05]))
    text = "\n".join(paired_markdown(rows, "episodes"))
    assert "parallax" not in text.splitlines()[0] and "| model | +11.67 [" in text
    assert interval_text(None) == "-" and interval_text({"mean": 0.01, "low": -0.002, "high": 0.02}) == "+1.00 [-0.20, +2.00]"
