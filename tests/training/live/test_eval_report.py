"""Closed-loop summaries equal a table computed by hand."""

import pyarrow as pa
import pytest

from training.live.report import summarise

# (episode, policy, step, score, correct, face_lost); true_score = score here
ROWS = [(0, "stay", 0, 0.5, True, False), (0, "stay", 1, 0.5, True, False),
        (0, "model", 0, 0.5, True, False), (0, "model", 1, 0.9, True, False),
        (1, "stay", 0, 0.6, False, False), (1, "stay", 1, 0.6, False, False),
        (1, "model", 0, 0.6, False, False), (1, "model", 1, 0.0, False, True)]


def table() -> pa.Table:
    episode, policy, step, score, correct, lost = zip(*ROWS)
    return pa.table({"episode": pa.array(episode, pa.int32()), "policy": list(policy), "step": pa.array(step, pa.int16()),
                     "score": list(score), "true_score": list(score), "correct": list(correct), "face_lost": list(lost),
                     "start_redraws": pa.array([1 if e == 0 else 0 for e in episode], pa.int16())})


def test_per_step_numbers_by_hand():
    summary = summarise(table())
    assert summary["steps"] == 1 and summary["episodes"] == 2 and list(summary["policies"]) == ["stay", "model"]
    assert summary["start_redraws"] == {"total": 1, "episodes_redrawn": 1, "max": 1, "starts_without_face": 0}
    stay, model = summary["policies"]["stay"], summary["policies"]["model"]
    assert stay["unfiltered"][1] == pytest.approx({"step": 1, "episodes": 2, "score_mean": 0.55, "score_std": 0.05,
                                                   "true_score_mean": 0.55, "rank1": 0.5, "face_lost_rate": 0.0})
    assert model["unfiltered"][1] == pytest.approx({"step": 1, "episodes": 2, "score_mean": 0.45, "score_std": 0.45,
                                                    "true_score_mean": 0.45, "rank1": 0.5, "face_lost_rate": 0.5})
    # the face-lost view drops episode 1 of the model (it lost the face at step 1), at every step
    assert model["face_lost_removed"][0] == pytest.approx({"step": 0, "episodes": 1, "score_mean": 0.5, "score_std": 0.0,
                                                           "true_score_mean": 0.5, "rank1": 1.0, "face_lost_rate": 0.0})
    assert model["face_lost_removed"][1]["score_mean"] == pytest.approx(0.9)
    assert model["episodes_with_face_lost"] == 1 and stay["episodes_with_face_lost"] == 0
    assert all(a == pytest.approx(b) for a, b in zip(stay["face_lost_removed"], stay["unfiltered"]))
    assert summary["final_gain_over_stay"] == pytest.approx({"stay": 0.0, "model": -0.1})


def test_a_policy_that_loses_every_episode_has_empty_filtered_steps():
    rows = table().to_pylist()
    for row in rows:
        if row["policy"] == "model" and row["step"] == 1:
            row["face_lost"], row["score"] = True, 0.0
    summary = summarise(pa.Table.from_pylist(rows, schema=table().schema))
    removed = summary["policies"]["model"]["face_lost_removed"]
    assert [r["episodes"] for r in removed] == [0, 0] and removed[1]["score_mean"] is None
