"""Replay on hand-made grids (known answers) and on the real smoke version."""

import numpy as np
import pytest

from training import replay
from training.offline import report as replay_report
from training.offline import walks
from training.offline.walks import NO_DECISION, GridOracle, Grids, RandomReplay, StayReplay, TablePolicy, starts, walk


def make_grids(score: np.ndarray, detected: np.ndarray | None = None, border: int = 1) -> Grids:
    score = np.asarray(score, dtype=np.float64)[None] if np.ndim(score) == 2 else np.asarray(score, dtype=np.float64)
    detected = score > 0 if detected is None else detected
    n, rows, cols = score.shape
    keys = np.array([[[f"s{s:06d}_y{y:02d}_x{x:02d}" if detected[s, y, x] else "" for x in range(cols)] for y in range(rows)]
                     for s in range(n)], dtype=object)
    return Grids(np.arange(n), np.where(detected, score, 0.0), detected, detected & (score > 0.5), keys, border, "val")


def ridge(rows: int = 7, cols: int = 9, at: int = 6) -> np.ndarray:
    """Scores peak on column `at` and fall off linearly to either side."""
    x = np.arange(cols)
    return np.tile(0.9 - 0.1 * np.abs(x - at), (rows, 1))


def test_grid_oracle_climbs_the_ridge_and_stays_there():
    grids = make_grids(ridge())
    start = np.array([[0, 3, 1]])
    out = walk(grids, start, GridOracle(), steps=8)
    assert out["gx"][0].tolist() == [1, 2, 3, 4, 5, 6, 6, 6, 6]
    assert out["gy"][0].tolist() == [3] * 9  # ties on the other axis keep it still
    assert out["score"][0, -1] == pytest.approx(0.9)


def test_a_table_policy_pointing_at_the_ridge_reaches_it_from_both_sides():
    grids = make_grids(ridge())
    dh = np.sign(6 - np.arange(9))[None, None, :].repeat(7, axis=1).astype(np.int8)
    policy = TablePolicy(dh, np.zeros_like(dh))
    out = walk(grids, np.array([[0, 2, 0], [0, 4, 8]]), policy, steps=6)
    assert out["gx"][:, -1].tolist() == [6, 6]
    assert out["gx"][1].tolist() == [8, 7, 6, 6, 6, 6, 6]


def test_moves_off_the_grid_are_blocked_and_undo_uses_the_move_made():
    score = ridge()
    score[:, 0] = 0.0  # the left edge column: face lost
    grids = make_grids(score)
    left = np.full((1, 7, 9), -1, np.int8)
    left[:, :, 0] = NO_DECISION  # no decision where the face is lost (as for a column that labels detected cells)
    up = np.full_like(left, -1)
    up[:, :, 0] = NO_DECISION
    out = walk(grids, np.array([[0, 0, 1]]), TablePolicy(left, up), steps=4)
    # step 1: moves to (gx 0, gy 0), the corner: gy was already 0, so only the left move happened
    assert out["gx"][0].tolist() == [1, 0, 1, 0, 1] and out["gy"][0].tolist() == [0, 0, 0, 0, 0]
    assert (out["gx"] >= 0).all() and (out["gy"] >= 0).all()
    assert not out["detected"][0, 1] and out["score"][0, 1] == 0.0


def test_no_decision_on_a_detected_cell_means_stay():
    grids = make_grids(ridge())
    none = np.full((1, 7, 9), NO_DECISION, np.int8)
    out = walk(grids, np.array([[0, 3, 3]]), TablePolicy(none, none), steps=3)
    assert out["gx"][0].tolist() == [3, 3, 3, 3]


def test_random_is_seeded_and_stay_never_moves():
    grids = make_grids(ridge())
    start = starts(grids, "interior")
    a, b = walk(grids, start, RandomReplay(), 5, seed=3), walk(grids, start, RandomReplay(), 5, seed=3)
    assert (a["gx"] == b["gx"]).all() and (a["gy"] == b["gy"]).all()
    still = walk(grids, start, StayReplay(), 5)
    assert (still["gx"] == start[:, 2:3]).all()


def test_start_sets():
    grids = make_grids(np.ones((2, 8, 10)) * 0.5, border=3)
    interior = starts(grids, "interior")
    assert len(interior) == 2 * 2 * 4 and interior[:, 1].min() == 3 and interior[:, 1].max() == 4
    center = starts(grids, "center")
    assert sorted(map(tuple, center[center[:, 0] == 0][:, 1:].tolist())) == [(3, 4), (3, 5), (4, 4), (4, 5)]


def test_summary_gains_and_fractions():
    grids = make_grids(ridge())
    start = starts(grids, "interior")
    results = {"interior": {"stay": walk(grids, start, StayReplay(), 6), "grid-oracle": walk(grids, start, GridOracle(), 6)}}
    best = walks.optimum(grids, start, 6)
    summary = replay_report.summarise(results, {"interior": grids.detected[start[:, 0], start[:, 1], start[:, 2]]},
                                      {"interior": best}, {"interior": grids.scene_ids[start[:, 0]]})
    oracle, stay = summary["interior"]["all"]["grid-oracle"], summary["interior"]["all"]["stay"]
    assert oracle["fraction_of_oracle_gain"] == pytest.approx(1.0) and oracle["gain_over_stay"] > 0
    assert summary["interior"]["undetected"]["stay"]["walks"] == 0
    # regrets: against the optimum (>= 0 for every policy) and the oracle (0 for itself)
    assert stay["regret_optimum"] == pytest.approx(best.mean() - stay["final_score"]) and oracle["regret_oracle"] == 0
    assert oracle["regret_optimum"] >= 0 and stay["regret_oracle"] == pytest.approx(oracle["gain_over_stay"])
    paired = stay["paired"]["oracle"]
    assert paired["mean"] == pytest.approx(-oracle["gain_over_stay"]) and paired["low"] <= paired["mean"] <= paired["high"]
    assert "oracle" not in oracle["paired"] and oracle["paired"]["stay"]["mean"] == pytest.approx(oracle["gain_over_stay"])


@pytest.mark.slow
def test_labels_policy_equals_following_the_labels_by_hand(smoke_labelled):
    from labelers.store import read_labels
    from schemas.info import open_version
    from schemas.tables import label_vectors
    from training.policies.moves import axis_moves

    version = open_version(smoke_labelled)
    grids = walks.load_grids(version, "val")
    policy = walks.label_policy(version, grids, "ec")
    table, _ = read_labels(version)
    h, valid = label_vectors(table.column("ec"), "h")
    v, _ = label_vectors(table.column("ec"), "v")
    keys = table.column("key").to_pylist()
    move_of = {k: (int(axis_moves(h[i:i + 1])[0]), int(axis_moves(v[i:i + 1])[0])) for i, k in enumerate(keys) if valid[i]}
    start = starts(grids, "interior")
    out = walk(grids, start, policy, steps=4)
    n, rows, cols = grids.shape
    for w, (s, y, x) in enumerate(start.tolist()):
        last = (0, 0)
        for step in range(4):
            assert (out["gx"][w, step], out["gy"][w, step]) == (x, y)
            key = grids.keys[s, y, x]
            if not grids.detected[s, y, x]:
                move = (-last[0], -last[1])
            else:
                move = move_of.get(key, (0, 0))
            nx, ny = min(max(x + move[0], 0), cols - 1), min(max(y + move[1], 0), rows - 1)
            last, x, y = (nx - x, ny - y), nx, ny


@pytest.mark.slow
def test_replay_cli_writes_its_outputs(smoke_labelled, tmp_path):
    import json

    import pyarrow.parquet as pq

    assert replay.main(["--data", str(smoke_labelled), "--out", str(tmp_path), "--steps", "3", "--no-progress"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    policies = set(summary["results"]["interior"]["all"])
    assert {"stay", "random", "grid-oracle", "labels:ec", "parallax"} <= policies
    table = pq.read_table(tmp_path / "replay.parquet")
    assert set(table.column("step").to_pylist()) == {0, 1, 2, 3}
    assert "gain over stay" in (tmp_path / "results.md").read_text()


def test_replay_cli_bad_requests(tmp_path, capsys):
    assert replay.main(["--data", str(tmp_path / "nothing")]) == 2
    assert "no dataset version" in capsys.readouterr().err
    assert replay.main(["--data", str(tmp_path), "--steps", "0"]) == 2
    assert "--steps" in capsys.readouterr().err
    assert replay.main(["--data", str(tmp_path), "--media", "-1"]) == 2
    assert "--media -1 is out of range" in capsys.readouterr().err


def test_replay_media_draw_the_walks_of_a_scene_with_the_labels_asked_for(smoke_labelled, tmp_path, capsys):
    import json

    assert replay.main(["--data", str(smoke_labelled), "--out", str(tmp_path / "r"), "--media", "1", "--media-labels", "ec",
                        "--steps", "3", "--no-progress"]) == 0
    meta = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert meta["media"]["labels"] == "ec" and len(meta["media"]["scenes"]) == 1  # the smoke version has 1 val scene
    scene = tmp_path / "r" / "media" / f"scene-{meta['media']['scenes'][0]:04d}"
    assert (scene / "walks.png").is_file() and (scene / "grid-optimal.mp4").is_file() and (scene / "labels_ec-filmstrip.png").is_file()
    assert replay.main(["--data", str(smoke_labelled), "--out", str(tmp_path / "bad"), "--media", "1", "--media-labels", "nosuch"]) == 2
    assert "--media-labels 'nosuch'" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_agreement_counts_only_axes_where_the_label_moves():
    grids = make_grids(ridge(3, 3, 1), border=0)
    dh = np.ones((1, 3, 3), np.int8)
    dv = np.zeros((1, 3, 3), np.int8)
    labels = {"s000000_y00_x00": (1, 0), "s000000_y00_x01": (-1, 1), "s000000_y00_x02": (0, -1)}
    got = walks.agreement(TablePolicy(dh, dv), grids, labels)
    assert got == {"h": 0.5, "cells_h": 2, "v": 0.0, "cells_v": 2}


def test_a_table_policy_acts_on_a_lost_face_where_it_has_a_decision_and_undoes_elsewhere():
    grids = Grids(np.array([0]), np.zeros((1, 3, 3)), np.zeros((1, 3, 3), bool), np.zeros((1, 3, 3), bool),
                  np.full((1, 3, 3), "", dtype=object), 0, "val")  # no face detected anywhere
    dh = np.full((1, 3, 3), NO_DECISION, np.int8)
    dv = np.full((1, 3, 3), NO_DECISION, np.int8)
    dh[0, 1, 1], dv[0, 1, 1] = 1, 0  # the centre cell has a decision (a policy trained on lost faces)
    policy = TablePolicy(dh, dv)
    s, y, x = np.array([0, 0]), np.array([1, 0]), np.array([1, 0])
    last = np.array([[0, 1], [1, 1]])
    np.testing.assert_array_equal(policy.moves_for(grids, s, y, x, last, None), [[1, 0], [-1, -1]])
