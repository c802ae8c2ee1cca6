"""activeface-rl: the fine-tuned and memory actors train, select, replay, resume and fly; bad requests are one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch


def _common(version, checkpoint, out):
    return ["--data", str(version), "--checkpoint", str(checkpoint), "--out", str(out), "--holdout", "1", "--border", "1",
            "--threads", "1", "--workers", "0", "--no-progress"]


def test_finetune_writes_a_trial_checkpoint_that_replays_and_flies(rl_cache, tmp_path):
    from training.rl.cli import main
    from training.trial.policy import TrialPolicy

    version, checkpoint, _ = rl_cache
    out = tmp_path / "ft"
    assert main(["finetune", *_common(version, checkpoint, out), "--updates", "4", "--eval-every", "2", "--scenes", "1"]) == 0
    record = json.loads((out / "finetune.json").read_text())
    assert [r["update"] for r in record["curve"]] == [0, 2, 4] and record["selected"]["update"] in (0, 2, 4)
    assert record["curve"][0]["held_out_gain"] == max(r["held_out_gain"] for r in record["curve"]) or record["selected"]["update"] > 0
    assert "gain_over_stay" in record["replay"]["interior_detected"] and (out / "curve.png").is_file()
    assert not (out / "finetune-state.pt").exists()  # done: nothing left to resume
    policy = TrialPolicy(str(out / "trial.pt"))  # a trial checkpoint: every reader flies it
    assert policy.net.args.reads_left


@pytest.mark.parametrize("method", ["finetune", "memory"])
def test_an_interrupted_run_resumes_and_ends_as_the_whole_run_does(rl_cache, tmp_path, monkeypatch, method):
    import training.rl.finetune as finetune
    import training.rl.memory as memory

    version, checkpoint, _ = rl_cache
    base = dict(data=str(version), checkpoint=str(checkpoint), holdout=1, border=1, threads=1, workers=0, no_progress=True,
                eval_every=2, updates=4)
    if method == "finetune":
        settings, run, extra, state = finetune.FinetuneSettings, finetune.run_finetune, {"scenes": 1}, finetune.STATE_FILE
    else:
        settings, run, extra, state = memory.MemorySettings, memory.run_memory, {"starts": 4, "group": 2}, memory.STATE_FILE
    whole = run(settings(out=str(tmp_path / "whole"), **base, **extra))
    calls = {"n": 0}
    target = finetune.Finetune if method == "finetune" else memory.Walker
    name = "update" if method == "finetune" else "walk"
    original = getattr(target, name)

    def stop_after_three(self, *args, **kwargs):
        if not kwargs and args and isinstance(args[-1], torch.Generator) or method == "finetune":
            calls["n"] += 1
            if calls["n"] == 4:
                raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(target, name, stop_after_three)
    with pytest.raises(KeyboardInterrupt):
        run(settings(out=str(tmp_path / "split"), **base, **extra))
    assert (tmp_path / "split" / state).is_file()
    monkeypatch.setattr(target, name, original)
    resumed = run(settings(out=str(tmp_path / "split"), **base, **extra))
    assert [r["held_out_gain"] for r in resumed["curve"]] == [r["held_out_gain"] for r in whole["curve"]]
    assert resumed["replay"] == whole["replay"] and not (tmp_path / "split" / state).exists()
    with pytest.raises(Exception, match="other settings"):  # a state file of other settings is refused, not mixed in
        run(settings(out=str(tmp_path / "split2"), **base, **extra))  # (a fresh folder runs)
        torch.save({"settings": {}}, tmp_path / "split2" / state)
        run(settings(out=str(tmp_path / "split2"), **base, **extra))


def test_the_memory_actor_starts_as_the_imitation_net_and_flies_live(rl_cache, tmp_path):
    from schemas.info import open_version
    from training.live.policies import make_policy
    from training.offline.walks import walk
    from training.policies.moves import Context
    from training.rl.actor import MemoryPolicy
    from training.rl.cli import main
    from training.rl.memory import Memory, MemoryReplay
    from training.trial.fit import SplitData, policy_on
    from training.trial.net import load_trial
    from training.trial.settings import TrialSettings

    version, checkpoint, _ = rl_cache
    net, inputs, state = load_trial(checkpoint)
    val = SplitData(open_version(version), "val", net.args, 10, 0, False, border=1)
    from training.rl.shared import GridBatch

    memory = Memory(GridBatch(net, inputs, val, progress=False).seen.shape[1], len(net.args.features))
    start = np.argwhere(val.grids.detected)
    imitation = walk(val.grids, start, policy_on(net, inputs, val, TrialSettings(data=str(version), out="x", args=net.args)), 10)
    fresh = walk(val.grids, start, MemoryReplay(net, inputs, memory, val, 10, 0.0), 10)
    assert np.array_equal(fresh["score"], imitation["score"])  # a zero correction: the imitation net's walks exactly

    out = tmp_path / "mem"
    assert main(["memory", *_common(version, checkpoint, out), "--updates", "4", "--eval-every", "2", "--starts", "4", "--group", "2"]) == 0
    record = json.loads((out / "memory.json").read_text())
    assert [r["update"] for r in record["curve"]] == [0, 2, 4] and record["env_steps_per_update"] == 4 * 2 * 10
    policy = make_policy("model", checkpoint=str(out / "memory.pt"))
    assert isinstance(policy, MemoryPolicy)
    from training.crops.reader import shard_index

    shards = shard_index([str(p) for p in open_version(version).shard_files("val")])
    crops = shards.read(shards.keys()[0])
    policy.begin()
    ctx = lambda crops, last, left: Context(crops, last, np.random.default_rng(0), look=lambda dh, dv: 0.0,  # noqa: E731
                                            features=np.zeros(len(net.args.features) and 8, np.float32), left=left)
    move = policy.decide(ctx(crops, (0, 0), 10))
    assert move in [tuple(m) for m in np.array([(dh, dv) for dv in (0, -1, 1) for dh in (0, -1, 1)]).tolist()]
    assert policy.decide(ctx(None, (1, 0), 9)) == (-1, 0)  # face lost: undo, and remember it
    assert policy.hidden is not None and float(policy.hidden.abs().sum()) > 0
    with pytest.raises(Exception, match="memory actor"):  # the memoryless reader refuses it rather than dropping the memory
        from training.trial.policy import TrialPolicy

        TrialPolicy(str(out / "memory.pt"))
    assert torch.load(out / "memory.pt", weights_only=True)["kind"] == "rl-memory"


@pytest.mark.parametrize("argv, needle", [
    (["memory", "--updates", "0"], "--updates 0"),
    (["memory", "--group", "1"], "--group 1"),
    (["memory", "--lr", "nan"], "--lr nan"),
    (["finetune", "--kl", "-1"], "--kl -1"),
    (["memory", "--holdout", "5"], "leaves nothing to train on"),
])
def test_bad_rl_requests_are_one_error_line_and_write_nothing(rl_cache, tmp_path, capsys, argv, needle):
    from tests.hostile.common import assert_refused
    from training.rl.cli import main

    version, checkpoint, _ = rl_cache
    out = tmp_path / "never"
    capsys.readouterr()
    code = main(argv[:1] + _common(version, checkpoint, out) + argv[1:])
    assert_refused(code, capsys.readouterr().err, needle)
    assert not out.exists()


def test_ppo_from_scratch_trains_selects_replays_and_resumes(rl_cache, tmp_path, monkeypatch):
    from training.rl.cli import main
    from training.rl.ppo import STATE_AGENT, STATE_FILE, GridAgent

    version = str(rl_cache[0])
    argv = ["ppo", "--data", version, "--out", str(tmp_path / "ppo"), "--envs", "8", "--timesteps", "320", "--eval-every", "2",
            "--batch-size", "16", "--epochs", "1", "--holdout", "1", "--border", "1", "--threads", "1", "--no-progress"]
    import training.rl.ppo as ppo
    import training.rl.shared as shared

    real = shared.write_curve

    def interrupted(*args, **kwargs):  # the run is killed after its last selection, before it finishes
        raise KeyboardInterrupt

    monkeypatch.setattr(shared, "write_curve", interrupted)
    with pytest.raises(KeyboardInterrupt):
        ppo.run_ppo(ppo.PPOGridSettings(data=version, out=str(tmp_path / "ppo"), envs=8, timesteps=320, eval_every=2,
                                        batch_size=16, epochs=1, holdout=1, border=1, threads=1, no_progress=True))
    assert (tmp_path / "ppo" / STATE_FILE).is_file() and (tmp_path / "ppo" / STATE_AGENT).is_file()
    monkeypatch.setattr(shared, "write_curve", real)
    assert main(argv) == 0  # resumed: every step was done, so it only replays and writes
    record = json.loads((tmp_path / "ppo" / "ppo.json").read_text())
    assert [r["update"] for r in record["curve"]] == [0, 2, 4] and "gain_over_stay" in record["replay"]["interior_detected"]
    assert not (tmp_path / "ppo" / STATE_FILE).exists() and (tmp_path / "ppo" / "curve.png").is_file()
    assert GridAgent(str(tmp_path / "ppo" / "agent.zip")).size == (48, 40)


def test_the_live_memory_policy_decides_as_its_replay_walker_on_the_same_views(rl_cache, tmp_path):
    """The live policy (one view at a time, crops decoded from the shards) and the replay walker (cached crops, batched)
    make the same moves along the same walk: what replay measures is what flies."""
    from schemas.info import open_version
    from training.crops.reader import shard_index
    from training.offline.walks import walk
    from training.policies.moves import Context
    from training.rl.actor import MemoryPolicy, load_memory
    from training.rl.memory import Memory, MemoryReplay, save_memory
    from training.rl.shared import GridBatch
    from training.trial.fit import SplitData
    from training.trial.net import load_trial

    version, checkpoint, _ = rl_cache
    net, inputs, state = load_trial(checkpoint)
    data = open_version(version)
    seen = GridBatch(net, inputs, SplitData(data, "val", net.args, 10, 0, False, border=1), progress=False).seen.shape[1]
    memory = Memory(seen, len(net.args.features))
    torch.manual_seed(0)
    torch.nn.init.normal_(memory.out.weight, std=2.0)  # a memory whose correction matters (a trained one may still be ~0)
    save_memory(tmp_path / "memory.pt", net, inputs, memory, state, data, 10, 0.0)
    net, inputs, memory, state = load_memory(tmp_path / "memory.pt")
    val = SplitData(data, "val", net.args, 10, 0, False, border=1)
    start = np.argwhere(val.grids.detected)
    walks = walk(val.grids, start, MemoryReplay(net, inputs, memory, val, 10, 0.0), 10)
    shards = shard_index([str(p) for p in data.shard_files("val")])
    features = {k: f for k, f in zip(val.cache.keys.tolist(), val.cache.features)}
    policy = MemoryPolicy(str(tmp_path / "memory.pt"))
    imitation = walk(val.grids, start, MemoryReplay(net, inputs, Memory(seen, len(net.args.features)), val, 10, 0.0), 10)
    assert not np.array_equal(imitation["gx"], walks["gx"]) or not np.array_equal(imitation["gy"], walks["gy"])  # memory moves it
    checked = 0
    for w in range(len(start)):
        xs, ys = walks["gx"][w].astype(int), walks["gy"][w].astype(int)
        moved = np.stack([np.diff(xs), np.diff(ys)], 1)
        policy.begin()
        last = (0, 0)
        for step in range(10):
            key = val.grids.keys[start[w, 0], ys[step], xs[step]]
            crops = shards.read(key) if key else None
            ctx = Context(crops, last, np.random.default_rng(0), look=lambda dh, dv: 0.0, features=features.get(key), left=10 - step)
            decided = policy.decide(ctx)
            if tuple(moved[step]) != decided:  # blocked at the grid's edge: the walk made a shorter move than decided
                assert any(not 0 <= c + d < n for c, d, n in ((xs[step], decided[0], val.grids.shape[2]),
                                                              (ys[step], decided[1], val.grids.shape[1])))
                break
            last = decided
            checked += 1
    assert checked >= 2 * len(start)  # steps compared before a walk first meets an edge


def test_the_replay_table_pairs_the_rl_actors_with_the_imitation_on_every_start_group(rl_cache, tmp_path):
    from benchmarks.rl import main as table
    from training.rl.cli import main

    version, checkpoint, _ = rl_cache
    mem = tmp_path / "mem"
    assert main(["memory", *_common(version, checkpoint, mem), "--updates", "2", "--eval-every", "2", "--starts", "4", "--group", "2"]) == 0
    out = tmp_path / "rl.json"
    assert table(["--data", str(version), "--imitation", f"s0={checkpoint}", "--memory", f"s0={mem / 'memory.pt'}", "--out", str(out)]) == 0
    groups = json.loads(out.read_text())["groups"]
    assert set(groups) == {"interior_detected", "center_detected", "interior_all"}  # `--start any` is replay's interior_all
    assert groups["interior_all"]["walks"] >= groups["interior_detected"]["walks"] > 0
    for group in groups.values():
        gains = group["gain_over_stay"]
        assert gains["stay"] == 0 and gains["grid-optimal"] == max(gains.values())  # nothing walks above the exact optimum
        assert set(group["paired"]["memory"]) == {"imitation", "parallax", "grid-oracle", "follower"}
        assert list(group["seeds"]["memory"]) == ["s0"]
