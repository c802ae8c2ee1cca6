"""The closed-loop evaluator on the smoke dataset, every scenario, every policy."""

import numpy as np
import pyarrow.parquet as pq
import pytest

from core.registry import UnknownName
from training import evaluate, train
from training.live.policies import POLICIES, make_policy
from training.policies.crop import ModelPolicy
from training.policies.moves import Context

pytestmark = pytest.mark.slow
ARGS = ["--episodes", "3", "--steps", "2", "--no-progress"]


@pytest.fixture(scope="module")
def checkpoint(smoke_labelled, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval-runs")
    assert train.main(["--labels", "ec", "--data", str(smoke_labelled), "--out", str(out), "--name", "r", "--backbone", "resnet18",
                      "--max-steps", "1", "--batch-size", "4", "--no-progress"]) == 0
    return out / "r" / "best.pt"


@pytest.fixture(scope="module")
def indoor(checkpoint, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval-indoor")
    assert evaluate.main(["--checkpoint", str(checkpoint), *ARGS, "--workers", "1", "--out", str(out)]) == 0
    return out


def test_policy_registry():
    assert set(POLICIES) == {"model", "stay", "random", "oracle", "parallax", "parallax-memory"}
    with pytest.raises(UnknownName, match="unknown policy"):
        make_policy("teleport")


def test_outputs_and_episode_table(indoor):
    for name in ("episodes.parquet", "summary.json", "results.md", "curves.png"):
        assert (indoor / name).is_file(), name
    table = pq.read_table(indoor / "episodes.parquet").to_pylist()
    assert len(table) == 3 * 5 * 3  # episodes x policies x (steps + 1)
    text = (indoor / "results.md").read_text()
    assert "unfiltered" in text and "Face-lost episodes removed" in text and "Start redraws" in text


def test_centre_starts_are_redrawn_until_a_face_shows_and_any_keeps_them(checkpoint, indoor, tmp_path):
    import json

    rows = pq.read_table(indoor / "episodes.parquet").to_pylist()
    summary = json.loads((indoor / "summary.json").read_text())
    starts = [r for r in rows if r["step"] == 0 and r["policy"] == "stay"]
    assert summary["start_redraws"]["total"] == sum(r["start_redraws"] for r in starts)
    assert all(not r["face_lost"] or r["start_redraws"] == 20 for r in starts)
    assert evaluate.main(["--checkpoint", str(checkpoint), *ARGS, "--workers", "1", "--start", "any", "--policies", "stay",
                         "--out", str(tmp_path)]) == 0
    assert {r["start_redraws"] for r in pq.read_table(tmp_path / "episodes.parquet").to_pylist()} == {0}


def test_every_policy_starts_from_the_same_view_and_the_oracle_never_loses_at_step_1(indoor):
    rows = pq.read_table(indoor / "episodes.parquet").to_pylist()
    for episode in range(3):
        start = [r for r in rows if r["episode"] == episode and r["step"] == 0]
        assert len({(r["human_id"], r["offset_h"], r["offset_v"], r["score"], r["seed"]) for r in start}) == 1
        oracle = next(r for r in rows if r["episode"] == episode and r["policy"] == "oracle" and r["step"] == 1)
        stay = next(r for r in rows if r["episode"] == episode and r["policy"] == "stay" and r["step"] == 1)
        assert oracle["true_score"] >= stay["true_score"]
    for r in rows:
        if r["face_lost"]:
            assert r["score"] == 0 and r["true_score"] == 0 and not r["correct"]


def test_same_seed_same_episodes_whatever_the_worker_count(checkpoint, indoor, tmp_path):
    assert evaluate.main(["--checkpoint", str(checkpoint), *ARGS, "--workers", "2", "--out", str(tmp_path)]) == 0
    assert pq.read_table(tmp_path / "episodes.parquet").equals(pq.read_table(indoor / "episodes.parquet"))


@pytest.mark.parametrize("scenario", ["urban", "over_the_shoulder"])
def test_other_scenarios_run_end_to_end(checkpoint, tmp_path, scenario):
    assert evaluate.main(["--checkpoint", str(checkpoint), *ARGS, "--workers", "1", "--scenario", scenario,
                         "--policies", "model,stay,oracle", "--out", str(tmp_path)]) == 0
    rows = pq.read_table(tmp_path / "episodes.parquet").to_pylist()
    assert {r["scenario"] for r in rows} == {scenario} and len(rows) == 3 * 3 * 3


def test_model_policy_undoes_its_last_move_when_the_face_is_lost(checkpoint):
    policy = ModelPolicy(str(checkpoint), soft=True)
    ctx = Context(crops=None, last_move=(1, -1), rng=np.random.default_rng(0), look=lambda dh, dv: 0.0)
    assert policy.decide(ctx) == (-1, 1)


def test_bad_requests(checkpoint, capsys, tmp_path):
    assert evaluate.main(["--checkpoint", str(checkpoint), "--policies", "model,teleport", "--out", str(tmp_path)]) == 2
    assert "unknown policies ['teleport']" in capsys.readouterr().err
    assert evaluate.main(["--policies", "model", "--out", str(tmp_path)]) == 2
    assert "needs --checkpoint" in capsys.readouterr().err
    assert evaluate.main(["--checkpoint", str(checkpoint), "--episodes", "3", "--media", "4", "--out", str(tmp_path / "m")]) == 2
    assert "--media 4 is out of range" in capsys.readouterr().err and not (tmp_path / "m").exists()


def test_media_change_no_episode_and_show_every_policy(checkpoint, indoor, tmp_path):
    assert evaluate.main(["--checkpoint", str(checkpoint), *ARGS, "--workers", "1", "--media", "1", "--out", str(tmp_path)]) == 0
    assert pq.read_table(tmp_path / "episodes.parquet").equals(pq.read_table(indoor / "episodes.parquet"))
    episode = tmp_path / "media" / "episode-0000"
    for name in ("model", "stay", "random", "oracle", "parallax"):
        assert (episode / f"{name}.mp4").stat().st_size > 0 and (episode / f"{name}-filmstrip.png").is_file()
    assert (episode / "side-by-side.png").is_file() and not (tmp_path / "media" / "episode-0001").exists()
    assert not (indoor / "media").exists()


@pytest.mark.xdist_group("ray")  # a local Ray instance would join another test's cluster
def test_ray_engine_gives_the_local_engine_s_episodes(checkpoint, indoor, tmp_path):
    assert evaluate.main(["--checkpoint", str(checkpoint), *ARGS, "--workers", "2", "--engine", "ray", "--out", str(tmp_path)]) == 0
    assert pq.read_table(tmp_path / "episodes.parquet").equals(pq.read_table(indoor / "episodes.parquet"))


def test_transfer_flies_a_checkpoint_among_another_source_s_val_humans(checkpoint, smoke_labelled, tmp_path, capsys):
    """--transfer: another version's val world, only where its humans are not the checkpoint's training version's."""
    import json

    from core.errors import ArgumentError
    from pipelines.cli import main as sweep
    from schemas.info import open_version
    from tests.conftest import SMOKE
    from training.live.evaluator import transfer_source
    from training.net.checkpoint import load_checkpoint

    assert sweep(["--config", str(SMOKE), "--set", "humans.seed=1", "--out", str(tmp_path / "data"), "--no-progress"]) == 0
    other = (tmp_path / "data" / "smoke" / "latest").resolve()  # 12 other generated identities
    flags = ["--checkpoint", str(checkpoint), *ARGS, "--workers", "1"]
    assert evaluate.main([*flags, "--data", str(other), "--out", str(tmp_path / "refused")]) == 2
    assert "--transfer" in capsys.readouterr().err  # another version is refused unless asked for
    assert evaluate.main([*flags, "--transfer", "--out", str(tmp_path / "own")]) == 2
    assert "--transfer needs a --data other than" in capsys.readouterr().err
    assert evaluate.main([*flags, "--data", str(other), "--transfer", "--out", str(tmp_path / "eval")]) == 0
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert summary["dataset"] == other.name and summary["trained_on"] == smoke_labelled.name
    with pytest.raises(ArgumentError, match="same humans"):  # a version of the same humans may hold the training identities
        transfer_source(load_checkpoint(checkpoint), open_version(smoke_labelled))
