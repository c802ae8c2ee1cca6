"""Flying with a memory of lost faces (--avoid-lost): replay walks, the trial net's rankings, live decisions, the env."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from labelers.plan import MOVES
from training.offline.walks import NO_DECISION, Grids, RememberingPolicy, TablePolicy, walk
from training.trial.settings import TrialArgs

RIGHT, DOWN_RIGHT = 2, 8  # indices of (1, 0) and (1, 1) in MOVES
assert tuple(MOVES[RIGHT]) == (1, 0) and tuple(MOVES[DOWN_RIGHT]) == (1, 1)


def grids_of(score: np.ndarray) -> Grids:
    score = np.asarray(score, np.float64)[None]
    detected = score > 0
    keys = np.where(detected, "k", "").astype(object)
    return Grids(np.arange(1), score, detected, detected, keys, 0, "val")


def ranked_everywhere(grids: Grids, *order: int) -> np.ndarray:
    """(1, S, rows, cols, 9): the same ranking (these moves first, then the rest) on every detected cell."""
    rest = [i for i in range(9) if i not in order]
    ranked = np.broadcast_to(np.array([*order, *rest], np.int8), (*grids.shape, 9)).copy()
    ranked[~grids.detected] = -1
    return ranked[None]


def test_a_remembering_walk_never_moves_back_onto_a_lost_face():
    score = np.tile(np.linspace(0.5, 0.9, 5), (3, 1))
    score[1, 3] = 0.0  # the face is lost one cell right of the start
    grids = grids_of(score)
    start = np.array([[0, 1, 2]])
    # without memory: right onto the lost cell, undo, right again ... ending on the lost cell after an odd number of moves
    right = np.where(grids.detected, 1, NO_DECISION).astype(np.int8)
    plain = walk(grids, start, TablePolicy(right, np.zeros_like(right)), steps=5)
    assert plain["gx"][0].tolist() == [2, 3, 2, 3, 2, 3] and not plain["detected"][0, -1]
    # with memory: back at the start, right is known to lose the face, so the next best move (down-right) is taken
    remembering = walk(grids, start, RememberingPolicy(ranked_everywhere(grids, RIGHT, DOWN_RIGHT)), steps=5)
    assert remembering["gx"][0].tolist() == [2, 3, 2, 3, 4, 4] and remembering["gy"][0].tolist() == [1, 1, 1, 2, 2, 2]
    assert remembering["detected"][0, 2:].all() and remembering["score"][0, -1] == pytest.approx(0.9)
    # the same, with the fallback due on the last move: exploring then could not be undone, so it stays
    short = walk(grids, start, RememberingPolicy(ranked_everywhere(grids, RIGHT, DOWN_RIGHT)), steps=3)
    assert short["gx"][0].tolist() == [2, 3, 2, 2] and short["gy"][0].tolist() == [1] * 4
    # right is tried once; then stay, next in the ranking, is the best move that does not go back
    lonely = grids_of(np.array([[0.0, 0.0, 0.0], [0.0, 0.7, 0.0], [0.0, 0.0, 0.0]]))
    out = walk(lonely, np.array([[0, 1, 1]]), RememberingPolicy(ranked_everywhere(lonely, RIGHT)), steps=4)
    assert out["gx"][0].tolist() == [1, 2, 1, 1, 1] and out["gy"][0].tolist() == [1] * 5


def test_memory_changes_nothing_where_no_face_is_lost():
    rng = np.random.default_rng(3)
    grids = grids_of(rng.uniform(0.2, 0.9, (6, 7)))
    ranked = np.stack([rng.permutation(9) for _ in range(6 * 7 * 2)]).astype(np.int8).reshape(2, 1, 6, 7, 9)
    from training.trial.replay import LeftTablePolicy

    tables = [TablePolicy(*(MOVES[ranked[k, ..., 0]][..., axis].astype(np.int8) for axis in (0, 1))) for k in range(2)]
    start = np.array([[0, y, x] for y in range(6) for x in range(7)])
    for policy in (LeftTablePolicy(tables), tables[0]):
        rows = ranked if isinstance(policy, LeftTablePolicy) else ranked[:1]
        a, b = walk(grids, start, policy, steps=6), walk(grids, start, RememberingPolicy(rows), steps=6)
        for key in ("gx", "gy", "score"):
            np.testing.assert_array_equal(a[key], b[key])


@pytest.mark.parametrize("inputs", [("rgb", "depth"), ("rgb", "depth", "left")])
def test_a_net_s_first_ranked_move_is_its_move_stay_first_on_ties(inputs):
    from training.trial.net import TrialNet, moves_of, ranks_of

    net = TrialNet(TrialArgs(inputs=inputs, size=(32, 24), width=8))
    outputs = np.random.default_rng(0).integers(0, 3, (11 if "left" in inputs else 1, 50, 9)).astype(np.float32)  # many ties
    outputs[:, 0, :] = 1.0  # an exact tie everywhere: stay
    ranks = ranks_of(net, outputs, last_margin=0.5)
    moves = moves_of(net, outputs, last_margin=0.5)
    np.testing.assert_array_equal(MOVES[ranks[..., 0].astype(np.int64)], moves.reshape(-1, 50, 2) if moves.ndim == 2 else moves)
    assert (np.sort(ranks, axis=-1) == np.arange(9)).all()  # each ranking holds every move once
    assert (ranks[:, 0, 0] == 0).all()


def test_the_trial_policy_takes_its_best_move_that_avoids_lost_cells(tmp_path):
    from training.live.episodes import lost_moves
    from training.trial.net import Inputs, TrialNet, save_trial
    from training.trial.policy import TrialPolicy

    args = TrialArgs(inputs=("rgb", "depth"), size=(32, 24), width=8)
    torch.manual_seed(0)
    net = TrialNet(args)
    with torch.no_grad():  # a head whose best move is not stay, so that avoiding it shows
        net.head[-1].weight.zero_()
        net.head[-1].bias.copy_(torch.arange(9, dtype=torch.float32))
    for flag in (True, False):
        save_trial(tmp_path / f"{flag}.pt", net, Inputs(args), "v0", "d", [], avoid_lost=flag)
    rng = np.random.default_rng(0)
    obs = {"face": rng.integers(0, 255, (40, 30, 3), np.uint8), "depth": rng.integers(500, 900, (40, 30)).astype(np.uint16),
           "detected": 1, "features": None, "left": 3}
    remembering, forgetting = TrialPolicy(str(tmp_path / "True.pt")), TrialPolicy(str(tmp_path / "False.pt"))
    assert remembering.avoid_lost and not forgetting.avoid_lost
    best = remembering.action(obs | {"avoid": np.zeros(9, np.int8)})
    assert best == 8  # the largest output
    lost = {tuple(MOVES[8])}  # the best move's cell was seen without a face
    mask = np.array([tuple(m) in lost_moves(lost, 0, 0) for m in MOVES], np.int8)
    assert mask.tolist() == [0] * 8 + [1]
    assert remembering.action(obs | {"avoid": mask}) == 7  # the next best
    assert remembering.action(obs | {"avoid": mask, "left": 1}) == 0  # on the last move: stay, not an exploring move
    assert forgetting.action(obs | {"avoid": mask}) == 8  # a net trained without --avoid-lost ignores the memory
    everything = np.ones(9, np.int8)
    assert remembering.action(obs | {"avoid": everything}) == 8  # nothing is free: the best anyway


def test_avoid_lost_is_refused_for_the_per_axis_target():
    from training.trial.settings import TrialError, TrialSettings

    with pytest.raises(TrialError, match="--avoid-lost"):
        TrialSettings("d", "o", args=TrialArgs(inputs=("rgb",), target="axes"), avoid_lost=True)
    assert TrialSettings("d", "o", args=TrialArgs(inputs=("rgb",), target="value"), avoid_lost=True).avoid_lost


def test_the_env_s_avoid_mask_marks_moves_back_onto_lost_views(smoke_run):
    from dataclasses import replace

    from training.env import ActiveFaceEnv

    _, version = smoke_run
    env = ActiveFaceEnv(data=str(version), steps=3)
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space["avoid"].contains(obs["avoid"]) and not obs["avoid"].any()
        real = env._view
        env._view = lambda ih, iv: replace(real(ih, iv), detected=False) if (ih, iv) == (1, 0) else real(ih, iv)  # lost there
        obs, *_ = env.step(MOVES.tolist().index([1, 0]))
        assert obs["avoid"].tolist() == [1] + [0] * 8  # standing on the lost view: staying is the move onto it
        obs, *_ = env.step(MOVES.tolist().index([-1, 0]))
        assert obs["avoid"].tolist() == [0, 0, 1, 0, 0, 0, 0, 0, 0]  # back at the start: right leads onto it
        obs, _ = env.reset(seed=1)
        assert not obs["avoid"].any()  # a new episode forgets
    finally:
        env.close()


def test_a_trial_with_avoid_lost_replays_and_stores_it(smoke_run, tmp_path):
    from training.trial.__main__ import main
    from training.trial.policy import TrialPolicy

    _, version = smoke_run
    base = ["--data", str(version), "--size", "32x24", "--width", "8", "--epochs", "1", "--inputs", "rgb,depth,left",
            "--workers", "0", "--threads", "1", "--matrix", "", "--no-progress", "--last-margin"]
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        assert main(base + ["--out", str(tmp_path / "t"), "--avoid-lost"]) == 0
        assert main(base + ["--out", str(tmp_path / "axes"), "--avoid-lost", "--inputs", "rgb", "--target", "axes"]) != 0
    import json

    record = json.loads((tmp_path / "t" / "trial.json").read_text())
    assert record["settings"]["avoid_lost"] is True and "gain_over_stay" in record["iterations"][0]["interior_detected"]
    assert torch.load(tmp_path / "t" / "trial.pt", weights_only=True)["avoid_lost"] is True
    assert TrialPolicy(str(tmp_path / "t" / "trial.pt")).avoid_lost and not (tmp_path / "axes").exists()


def test_parallax_with_memory_stays_where_the_rule_would_go_back_onto_a_lost_face():
    from schemas.samples import encode_depth, encode_face
    from training.live.policies import make_policy
    from training.policies.moves import Context

    class Right:  # a rule that always says right
        def moves(self, depth_mm):
            return np.array([1]), np.array([0])

    policy = make_policy("parallax-memory")
    policy.rule = Right()
    crops = (encode_face(np.zeros((40, 30, 3), np.uint8), 90), encode_depth(np.full((40, 30), 800, np.uint16)))
    context = lambda **kw: Context(crops, (0, 0), np.random.default_rng(0), look=None, **kw)  # noqa: E731
    assert policy.decide(context()) == (1, 0)
    assert policy.decide(context(avoid=frozenset({(1, 0)}))) == (0, 0)
    assert policy.decide(context(avoid=frozenset({(1, 1)}))) == (1, 0)
    lost = Context(None, (1, 0), np.random.default_rng(0), look=None, avoid=frozenset({(0, 0)}))
    assert policy.decide(lost) == (-1, 0)  # face lost: undo, as the plain rule
