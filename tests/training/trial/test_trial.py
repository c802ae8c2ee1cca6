"""Policy trials: the input declaration, exact move-value targets, the crop cache, one trial end to end, live use."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
import torch

from labelers.plan import MOVES, best_walks, reachable
from schemas.inputs import BOOKKEEPING, CELL_FEATURES, CROP_INPUTS, PRIVILEGED, InputError, check_policy_inputs
from schemas.tables import SCENES, SCORES
from training.trial.targets import MoveValues, axes_labels, best_by_left

# ---- what a policy may read

def test_every_scores_column_is_declared_once():
    names = [c.name for c in SCORES.columns]
    kinds = [set(CELL_FEATURES), set(PRIVILEGED), BOOKKEEPING]
    for name in names:
        assert sum(name in k for k in kinds) == 1, f"scores column {name!r} must be declared in exactly one of schemas/inputs.py's sets"
    assert {"identity", "human_id"} <= set(PRIVILEGED) and {c.name for c in SCENES.columns} >= {"identity", "human_id"}


@pytest.mark.parametrize("name", ["true_score", "true_distance", "correct", "occlusion", "gx", "other_cells"])
def test_privileged_inputs_are_refused(name):
    with pytest.raises(InputError, match="privileged"):
        check_policy_inputs(["rgb", name])


def test_allowed_inputs_pass_and_unknown_ones_do_not():
    assert check_policy_inputs(["rgb", "depth", "det_confidence"]) == ("rgb", "depth", "det_confidence")
    assert check_policy_inputs(["depth", "cell"]) == ("depth",) + tuple(CELL_FEATURES)
    with pytest.raises(InputError, match="unknown policy input 'colour'"):
        check_policy_inputs(["colour"])
    with pytest.raises(InputError, match="twice"):
        check_policy_inputs(["rgb", "rgb"])
    with pytest.raises(InputError, match="no input"):
        check_policy_inputs([])
    assert set(CROP_INPUTS) == {"rgb", "depth"}
    assert check_policy_inputs(["rgb", "cell", "left"])[-1] == "left"  # the drone's own clock is no ground truth


def test_trial_args_refuse_privileged_inputs():
    from training.trial.net import TrialArgs

    with pytest.raises(InputError, match="privileged"):
        TrialArgs(inputs=("rgb", "true_score"))
    with pytest.raises(ValueError, match="move target only"):
        TrialArgs(inputs=("rgb", "left"), target="value")


# ---- targets

def _grids(seed=0, n=3, rows=7, cols=6):
    rng = np.random.default_rng(seed)
    score = rng.uniform(0, 1, (n, rows, cols))
    score[rng.uniform(size=score.shape) < 0.3] = 0.0  # undetected cells score 0
    return score


def test_move_values_are_the_dp_and_best_is_the_exact_plan():
    score = _grids()
    values = MoveValues.of(score, steps=10)
    rows, cols = score.shape[1:]
    full = reachable(score, 10)
    for s, y, x in [(0, 0, 0), (1, 3, 2), (2, 6, 5)]:
        for i, (dh, dv) in enumerate(MOVES):
            ny, nx = np.clip(y + dv, 0, rows - 1), np.clip(x + dh, 0, cols - 1)
            assert values.final[s, y, x, i] == full[9][s, ny, nx]
        # following `best` from a start reaches the optimum of a 10-step walk, as best_walks does
        walked = best_walks(score, np.array([[s, y, x]]), 10)
        assert walked["final"][0] == values.final[s, y, x].max() == full[10][s, y, x]
        dh, dv = MOVES[values.best[s, y, x]]
        assert (walked["gx"][0, 1] - x, walked["gy"][0, 1] - y) == (np.clip(x + dh, 0, cols - 1) - x, np.clip(y + dv, 0, rows - 1) - y)


def test_ties_go_to_staying_and_value_prefers_sooner_gains():
    score = np.zeros((1, 1, 5))
    score[0, 0, 4] = 1.0  # the best cell is 2 moves right of the middle: every first move can still reach it but left
    values = MoveValues.of(score, steps=10)
    middle = values.final[0, 0, 2]
    assert (middle[[0, 2]] == 1.0).all()  # stay and right both reach it ...
    assert MOVES[values.best[0, 0, 2]].tolist() == [1, 0]  # ... but right gets there sooner, so it is the plan
    value = values.value(0.1)[0, 0, 2]
    assert value.argmax() == 2 and value[2] > value[0]
    flat = MoveValues.of(np.full((1, 3, 3), 0.5), steps=10)
    assert (flat.best == 0).all()  # nothing to gain: stay


def test_a_follower_of_the_plan_per_moves_to_go_reaches_the_optimum_from_every_start():
    score = _grids(2, rows=9, cols=8)
    steps = 6
    best = best_by_left(score, steps)
    assert (best[steps] == MoveValues.of(score, steps).best).all() and (best[0] == 0).all()
    n, rows, cols = score.shape
    s, y, x = (a.ravel() for a in np.meshgrid(np.arange(n), np.arange(rows), np.arange(cols), indexing="ij"))
    start = (s, y.copy(), x.copy())
    for left in range(steps, 0, -1):
        dh, dv = MOVES[best[left, s, y, x]].T
        x, y = np.clip(x + dh, 0, cols - 1), np.clip(y + dv, 0, rows - 1)
    assert np.array_equal(score[s, y, x], reachable(score, steps)[steps][start])  # every walk ends at its exact optimum
    stationary = MoveValues.of(score, steps).best  # while the first move of the longest plan, repeated, need not
    one_left = best[1]
    assert (one_left != stationary).any()


def test_axes_labels_follow_the_exact_plan_spec():
    score = _grids(1)
    h, v = axes_labels(score, 10)
    assert h.shape == score.shape + (3,) and np.allclose(h.sum(-1), 1) and np.allclose(v.sum(-1), 1)
    values = MoveValues.of(score, 10)
    move = MOVES[values.best]  # where the exact plan moves on an axis with a unique best, the axis label agrees
    hard = (h.max(-1) == 1) & (move[..., 0] != 0)
    assert hard.any() and (h.argmax(-1)[hard] - 1 == move[..., 0][hard]).all()


# ---- the net and its checkpoint

def test_trial_net_shapes_and_checkpoint_round_trip(tmp_path):
    from training.trial.net import Inputs, TrialArgs, TrialCheckpointError, TrialNet, is_trial, load_trial, save_trial

    args = TrialArgs(inputs=("rgb", "depth", "det_confidence"), size=(32, 24), target="value", width=8)
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (5, 32, 24, 3), dtype=np.uint8)
    depth = rng.integers(0, 256, (5, 32, 24), dtype=np.uint8)
    features = rng.normal(size=(5, len(CELL_FEATURES))).astype(np.float32)
    inputs = Inputs(args).fit_features(features)
    net = TrialNet(args).eval()
    images, chosen = inputs.tensors(rgb, depth, features)
    assert images.shape == (5, 4, 32, 24) and chosen.shape == (5, 1)
    out = net(images, chosen)
    assert out.shape == (5, 9)
    path = save_trial(tmp_path / "trial.pt", net, inputs, "v1.0.0-x", str(tmp_path), [])
    assert is_trial(path)
    loaded, again, state = load_trial(path)
    assert state["dataset_version"] == "v1.0.0-x"
    torch.testing.assert_close(loaded(*again.tensors(rgb, depth, features)), out)
    timed = TrialArgs(inputs=("depth", "left"), size=(32, 24), width=8)
    with pytest.raises(InputError, match="'left'"):  # a net that reads the moves left needs them
        Inputs(timed).tensors(rgb, depth, features)
    images, chosen = Inputs(timed).tensors(rgb, depth, features, np.arange(5))
    assert images.shape == (5, 1, 32, 24) and torch.allclose(chosen[:, 0], torch.arange(5) / 10.0)
    timed_net = TrialNet(timed).eval()
    assert timed_net(images, chosen).shape == (5, 9)
    _, seven = Inputs(timed).tensors(rgb, depth, features, np.full(5, 7))  # replay's shortcut: the body once, the head per left
    torch.testing.assert_close(timed_net.decide_on(timed_net.look(images), Inputs(timed).with_left(chosen, 7)), timed_net(images, seven))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    assert not is_trial(tmp_path / "junk.pt")
    with pytest.raises(TrialCheckpointError, match="not a torch zip archive"):  # refused before torch reads it
        load_trial(tmp_path / "junk.pt")
    with zipfile.ZipFile(tmp_path / "broken.pt", "w") as archive:  # a zip whose pickle is damaged
        archive.writestr("archive/data.pkl", b"\x80\x04not a pickle")
    with pytest.raises(TrialCheckpointError, match="unreadable"):
        load_trial(tmp_path / "broken.pt")
    with pytest.raises(TrialCheckpointError, match="no trial checkpoint"):
        load_trial(tmp_path / "missing.pt")


# ---- on a real version: cache, one trial, live decisions

@pytest.fixture(scope="module")
def smoke_trial(smoke_run, tmp_path_factory):
    from training.trial.__main__ import main

    _, version = smoke_run
    out = tmp_path_factory.mktemp("trial")
    cache = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(cache))
        patch.delenv("ACTIVEFACE_CACHE", raising=False)
        code = main(["--data", str(version), "--out", str(out / "t"), "--size", "32x24", "--width", "8", "--epochs", "2",
                     "--inputs", "rgb,depth,det_confidence,distance",
                     "--dagger", "1", "--dagger-epochs", "1", "--workers", "0", "--threads", "1", "--matrix", str(out / "matrix"),
                     "--no-progress"])
    assert code == 0
    return version, out, cache


def test_cache_holds_every_stored_crop_as_the_live_policy_resizes_it(smoke_trial):
    from schemas.info import open_version
    from schemas.samples import decode_depth, decode_face
    from training.crops.reader import fit_crops, shard_index
    from training.trial.cache import cache_folder, crop_cache, depth_to_u8

    version_dir, _, cache_root = smoke_trial
    version = open_version(version_dir)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(cache_root))
        patch.delenv("ACTIVEFACE_CACHE", raising=False)
        folder = cache_folder(version, "val", (32, 24))
        assert folder.is_relative_to(cache_root) and (folder / "meta.json").is_file()
        cache = crop_cache(version, "val", (32, 24), workers=0, progress=False)
    shards = shard_index([str(p) for p in version.shard_files("val")])
    assert sorted(cache.keys.tolist()) == sorted(shards.keys())
    key = cache.keys[len(cache) // 2]
    face, depth = shards.read(key)
    rgb, depth_mm = fit_crops(decode_face(face), decode_depth(depth), (32, 24))
    i = int(np.flatnonzero(cache.keys == key)[0])
    assert np.array_equal(cache.rgb[i], rgb) and np.array_equal(cache.depth[i], depth_to_u8(depth_mm))


def test_building_the_cache_gives_the_caller_its_threads_back(smoke_run, tmp_path):
    """The build decodes on one thread; a trial that built its cache first trained on one thread too (2x per epoch)."""
    import torch

    from schemas.info import open_version
    from training.trial.cache import crop_cache

    _, version = smoke_run
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        with pytest.MonkeyPatch.context() as patch:
            patch.setenv("XDG_CACHE_HOME", str(tmp_path))
            patch.delenv("ACTIVEFACE_CACHE", raising=False)
            cache = crop_cache(open_version(version), "val", (32, 24), workers=0, progress=False)
        assert len(cache) > 0 and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_a_full_disk_at_the_cache_build_is_one_error_line_and_leaves_no_partial_cache(smoke_run, tmp_path, capsys):
    import errno
    import os

    from training.trial.__main__ import main

    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")

    _, version = smoke_run
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        patch.delenv("ACTIVEFACE_CACHE", raising=False)
        patch.setattr(os, "posix_fallocate", full)
        code = main(["--data", str(version), "--out", str(tmp_path / "t"), "--size", "32x24", "--epochs", "1",
                     "--workers", "0", "--threads", "1", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("error:") == 1 and "rgb.npy" in err and "MiB" in err
    assert not [p for p in (tmp_path / "cache").rglob("*") if p.is_dir() and ".tmp-" in p.name]
    assert not (tmp_path / "t" / "trial.pt").exists()


def test_trial_records_iterations_and_matrix(smoke_trial):
    _, out, _ = smoke_trial
    record = json.loads((out / "t" / "trial.json").read_text())
    assert [it["iteration"] for it in record["iterations"]] == [0, 1]
    assert record["iterations"][1]["samples"] > record["iterations"][0]["samples"]  # on-policy states were added
    row = record["iterations"][0]["interior_detected"]
    assert {"gain_over_stay", "paired"} <= set(row) and {"parallax", "oracle", "stay"} <= set(row["paired"])
    base = record["baselines"]["interior_detected"]
    assert base["grid-optimal"]["final_score"] >= base["grid-oracle"]["final_score"] - 1e-12
    assert base["follower"]["final_score"] == pytest.approx(base["grid-optimal"]["final_score"])  # the exact plan, as a table
    matrix = (out / "matrix.md").read_text()
    assert matrix.count("| t |") == 2 and "rgb+depth+det_confidence+distance" in matrix


def test_trial_checkpoint_flies_as_the_model_policy(smoke_trial):
    from schemas.info import open_version
    from training.crops.reader import shard_index
    from training.live.policies import make_policy
    from training.policies.moves import Context
    from training.trial.policy import TrialPolicy

    version_dir, out, _ = smoke_trial
    policy = make_policy("model", checkpoint=str(out / "t" / "trial.pt"), soft=False, none_threshold=0.0, acts_when_lost=False)
    assert isinstance(policy, TrialPolicy)
    version = open_version(version_dir)
    shards = shard_index([str(p) for p in version.shard_files("val")])
    crops = shards.read(shards.keys()[0])
    features = np.zeros(len(CELL_FEATURES), np.float32)
    move = policy.decide(Context(crops, (0, 0), np.random.default_rng(0), look=lambda dh, dv: 0.0, features=features))
    assert move in [tuple(m) for m in MOVES.tolist()]
    with pytest.raises(InputError, match="det_confidence"):  # the net reads cell features: a caller without them is refused
        policy.decide(Context(crops, (0, 0), np.random.default_rng(0), look=lambda dh, dv: 0.0))
    assert policy.decide(Context(None, (1, -1), np.random.default_rng(0), look=lambda dh, dv: 0.0)) == (-1, 1)  # lost: undo


def test_trial_refuses_bad_arguments(smoke_run, tmp_path, capsys):
    from training.trial.__main__ import main

    _, version = smoke_run
    assert main(["--data", str(version), "--out", str(tmp_path / "a"), "--inputs", "rgb,occlusion"]) != 0
    assert "privileged" in capsys.readouterr().err
    assert main(["--data", str(version), "--out", str(tmp_path / "b"), "--size", "big"]) != 0
    assert "--size 'big'" in capsys.readouterr().err
    assert main(["--data", str(version), "--out", str(tmp_path / "c"), "--epochs", "0"]) != 0
    assert "--epochs 0" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "c").exists()


def test_a_trial_that_reads_the_moves_left_replays_flies_and_acts_in_the_env(smoke_run, tmp_path):
    from schemas.info import open_version
    from training.crops.reader import shard_index
    from training.env import ActiveFaceEnv
    from training.policies.moves import Context
    from training.trial.__main__ import main
    from training.trial.policy import TrialPolicy

    _, version = smoke_run
    base = ["--data", str(version), "--size", "32x24", "--width", "8", "--epochs", "1", "--inputs", "rgb,depth,left",
            "--workers", "0", "--threads", "1", "--matrix", "", "--no-progress"]
    assert main(base + ["--out", str(tmp_path / "dagger"), "--dagger", "1"]) != 0  # refused: visited states have no moves to go
    assert not (tmp_path / "dagger").exists()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        assert main(base + ["--out", str(tmp_path / "t"), "--last-margin"]) == 0
    record = json.loads((tmp_path / "t" / "trial.json").read_text())
    assert record["settings"]["args"]["inputs"][-1] == "left" and "gain_over_stay" in record["iterations"][0]["interior_detected"]
    policy = TrialPolicy(str(tmp_path / "t" / "trial.pt"))
    env = ActiveFaceEnv(data=str(version), steps=2)
    try:
        obs, _ = env.reset(seed=0)
        assert obs["left"] == 2 and env.observation_space["left"].contains(obs["left"])
        obs, _, _, _, _ = env.step(policy.action(obs))
        assert obs["left"] == 1
        assert 0 <= policy.action(obs) < 9
    finally:
        env.close()
    shards = shard_index([str(p) for p in open_version(version).shard_files("val")])
    crops = shards.read(shards.keys()[0])
    assert policy.decide(Context(crops, (0, 0), np.random.default_rng(0), look=lambda dh, dv: 0.0, left=3)) in [tuple(m) for m in MOVES.tolist()]
    with pytest.raises(InputError, match="'left'"):  # a live caller that does not say the moves left is refused
        policy.decide(Context(crops, (0, 0), np.random.default_rng(0), look=lambda dh, dv: 0.0))
    # the last move's stay margin: tuned on the train walks, stored, and what replay and live decide with
    from training.trial.margin import MARGINS
    tuned = record["last_margin"]
    assert tuned["margin"] in MARGINS and set(tuned["curve"]) == {f"{m:g}" for m in MARGINS}
    assert tuned["curve"][f"{tuned['margin']:g}"] == max(tuned["curve"].values())
    assert torch.load(tmp_path / "t" / "trial.pt", weights_only=True)["last_margin"] == tuned["margin"] == policy.last_margin
    policy.last_margin = 1e9  # no move beats stay by that much: the last move stays, earlier ones are the net's
    context = lambda left: Context(crops, (0, 0), np.random.default_rng(0), look=lambda dh, dv: 0.0, left=left)  # noqa: E731
    assert policy.decide(context(1)) == (0, 0)
    policy.last_margin = -1e9  # stay never wins: the last move is a move
    assert policy.decide(context(1)) != (0, 0)
    with pytest.MonkeyPatch.context() as patch:  # without --last-margin (the default): no margin tuned or stored
        patch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        assert main(base + ["--out", str(tmp_path / "plain")]) == 0
    assert "last_margin" not in json.loads((tmp_path / "plain" / "trial.json").read_text())
    assert TrialPolicy(str(tmp_path / "plain" / "trial.pt")).last_margin == 0.0
    # --margin-holdout: those train scenes are left out of the fit and the margin is tuned on their walks alone
    assert main(base + ["--out", str(tmp_path / "h0"), "--margin-holdout", "1"]) != 0  # needs --last-margin
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
        assert main(base + ["--out", str(tmp_path / "h"), "--last-margin", "--margin-holdout", "1"]) == 0
        assert main(base + ["--out", str(tmp_path / "h9"), "--last-margin", "--margin-holdout", "1000"]) != 0  # nothing left to fit
    held = json.loads((tmp_path / "h" / "trial.json").read_text())
    assert held["last_margin"]["held_out_scenes"] == 1 and 0 < held["last_margin"]["walks"] <= tuned["walks"]
    assert held["iterations"][0]["samples"] < record["iterations"][0]["samples"]  # the held-out scene's cells are not fitted
    assert held["settings"]["margin_holdout"] == 1 and not (tmp_path / "h9").exists()


def test_trial_net_acts_on_the_gymnasium_env_s_rgbd_observations(smoke_trial):
    from training.env import ActiveFaceEnv
    from training.trial.policy import TrialPolicy

    version_dir, out, _ = smoke_trial
    policy = TrialPolicy(str(out / "t" / "trial.pt"))
    env = ActiveFaceEnv(data=str(version_dir), steps=3)
    try:
        obs, _ = env.reset(seed=0)
        assert obs["depth"].dtype == np.uint16 and obs["face"].shape[:2] == obs["depth"].shape
        assert obs["features"].shape == (len(CELL_FEATURES),) and obs["features"][0] == 1.0  # detected at the start
        for _ in range(3):
            action = policy.action(obs)
            assert 0 <= action < 9
            obs, _, _, truncated, _ = env.step(action)
        assert truncated
    finally:
        env.close()


def test_the_evaluator_flies_a_trial_checkpoint_live(smoke_trial, tmp_path):
    import pyarrow.parquet as pq

    from training.evaluate import main

    _, out, _ = smoke_trial
    assert main(["--checkpoint", str(out / "t" / "trial.pt"), "--episodes", "2", "--steps", "2", "--policies", "model,stay",
                 "--workers", "1", "--out", str(tmp_path / "eval"), "--no-progress"]) == 0
    table = pq.read_table(tmp_path / "eval" / "episodes.parquet")
    assert sorted(set(table.column("policy").to_pylist())) == ["model", "stay"] and table.num_rows == 2 * 2 * 3
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert summary["label_column"] == "trial:move"


def test_live_features_match_the_cached_table_features(smoke_run):
    import pyarrow as pa

    from schemas.info import open_version
    from schemas.tables import read_table
    from training.trial.cache import FEATURES, cell_features, feature_vector

    version = open_version(smoke_run[1])
    table = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files("val")])
    cached = cell_features(table, 640, 480)
    rows = table.to_pylist()
    for i in (int(np.argmax(table.column("detected").to_numpy(zero_copy_only=False))),
              int(np.argmin(table.column("detected").to_numpy(zero_copy_only=False)))):
        row = rows[i]
        outputs = {k: row[k] for k in FEATURES if k != "detected"} if row["detected"] else {}
        assert np.array_equal(feature_vector(row["detected"], outputs, 640, 480), cached[i])
    assert cached[:, FEATURES.index("box_x1")].max() <= 1.0 and cached[:, FEATURES.index("detected")].sum() > 0


def test_agreement_says_whether_replay_lies_inside_the_live_interval():
    from training.trial.matrix import agreement_markdown

    def d(mean, low=None, high=None):
        return {"mean": mean, "low": mean if low is None else low, "high": mean if high is None else high}

    compare = {"paired": {"model": {"parallax": d(0.01, -0.002, 0.02)}, "stay": {"parallax": d(-0.1, -0.12, -0.08)}, "parallax": {}}}
    replays = {"model": {"center_detected": {"paired": {"parallax": d(0.005)}},
                         "nearest": {"center_detected": {"paired": {"parallax": d(0.03)}}}}}
    baselines = {"center_detected": {"stay": {"paired": {"parallax": d(-0.2)}}},
                 "nearest": {"center_detected": {"stay": {"paired": {"parallax": d(-0.09)}}}}}
    table = agreement_markdown(compare, replays, baselines)
    model = next(line for line in table.splitlines() if line.startswith("| model"))
    stay = next(line for line in table.splitlines() if line.startswith("| stay"))
    assert model.split("|")[4].strip() == "yes" and model.split("|")[6].strip() == "no"
    assert stay.split("|")[4].strip() == "no" and stay.split("|")[6].strip() == "yes"
    assert "| parallax |" not in table


def test_the_agreement_file_reads_a_comparison_and_its_trials(tmp_path):
    import json

    from training.trial.matrix import write_agreement

    def d(mean, low, high):
        return {"mean": mean, "low": low, "high": high}

    (tmp_path / "compare").mkdir()
    (tmp_path / "compare" / "summary.json").write_text(json.dumps({"paired": {"s0": {"parallax": d(0.02, 0.01, 0.03)},
                                                                               "stay": {"parallax": d(-0.1, -0.12, -0.08)}}}))
    replay = {"center_detected": {"paired": {"parallax": d(0.025, 0.0, 0.05)}}, "nearest": {"center_detected": {"paired": {"parallax": d(0.04, 0, 0.1)}}}}
    baselines = {"center_detected": {"stay": {"paired": {"parallax": d(-0.11, -0.2, 0)}}}, "nearest": {"center_detected": {}}}
    (tmp_path / "s0").mkdir()
    (tmp_path / "s0" / "trial.json").write_text(json.dumps({"iterations": [{}, replay], "baselines": baselines}))
    text = write_agreement(tmp_path / "compare", {"s0": tmp_path / "s0"}, tmp_path / "agreement.md")
    assert (tmp_path / "agreement.md").read_text() == text
    s0 = next(line for line in text.splitlines() if line.startswith("| s0"))
    stay = next(line for line in text.splitlines() if line.startswith("| stay"))
    assert s0.split("|")[4].strip() == "yes" and s0.split("|")[6].strip() == "no" and stay.split("|")[4].strip() == "yes"
