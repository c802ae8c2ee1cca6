"""The trainer on the real smoke dataset: data join, run files, exact resume, bad input."""

import json
import shutil

import pyarrow.parquet as pq
import pytest
import torch

from schemas.info import LABELS_FILE, open_version
from schemas.samples import ShardError
from tests.conftest import relist
from training import experiments, train
from training.fit.data import DataSpec, batches, label_index

pytestmark = pytest.mark.slow
FAST = ["--backbone", "resnet18", "--batch-size", "2", "--no-progress"]


def run(version, out, *extra):
    return train.main(["--labels", "ec", "--data", str(version), "--out", str(out), *FAST, *extra])


def test_labels_join_by_key_whatever_the_row_order(smoke_labelled, tmp_path):
    copy = tmp_path / smoke_labelled.name
    shutil.copytree(smoke_labelled, copy)
    before = label_index(open_version(copy), "ec")
    table = pq.read_table(copy / LABELS_FILE)
    pq.write_table(table.take(list(reversed(range(table.num_rows)))), copy / LABELS_FILE)
    relist(copy, LABELS_FILE)
    after = label_index(open_version(copy), "ec")
    assert before.targets.keys() == after.targets.keys()
    for key, (h, v) in before.targets.items():
        assert (after.targets[key][0] == h).all() and (after.targets[key][1] == v).all()
    spec = DataSpec(open_version(copy), after, "train", 4)
    batch = next(batches(spec, 0))
    for i, key in enumerate(batch["key"]):
        assert torch.equal(batch["h"][i], torch.from_numpy(after.targets[key][0]))
    assert batch["image"].shape[1:] == (3, 160, 128) and batch["depth"].shape[1:] == (1, 160, 128)


def test_a_short_run_writes_every_run_file(smoke_labelled, tmp_path):
    assert run(smoke_labelled, tmp_path, "--max-steps", "4", "--name", "r") == 0
    folder = tmp_path / "r"
    for name in ("best.pt", "last.pt", "metrics.jsonl", "curves.png", "confusion.png", "config.json"):
        assert (folder / name).is_file(), name
    state = torch.load(folder / "last.pt", weights_only=True)
    assert state["dataset_version"] == open_version(smoke_labelled).info.version
    assert state["label_column"] == "ec" and state["label_hash"] == open_version(smoke_labelled).info.labels["ec"].hash
    assert state["state"]["step"] == 4 and {"optimizer", "scheduler", "model_args", "config", "rng"} <= set(state)
    row = json.loads((folder / "metrics.jsonl").read_text().splitlines()[0])
    assert {"train_h", "train_v", "train_depth", "val_total", "val_acc_h", "val_acc_v", "lr", "confusion"} <= set(row)


def test_resume_equals_an_uninterrupted_run(smoke_labelled, tmp_path):
    assert run(smoke_labelled, tmp_path, "--max-steps", "5", "--name", "straight") == 0
    assert run(smoke_labelled, tmp_path, "--max-steps", "2", "--name", "split") == 0  # stops inside epoch 0
    assert run(smoke_labelled, tmp_path, "--max-steps", "5", "--name", "split", "--resume") == 0
    a = torch.load(tmp_path / "straight" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "split" / "last.pt", weights_only=True)
    assert a["state"] == b["state"]
    for key in a["model"]:
        torch.testing.assert_close(a["model"][key], b["model"][key], rtol=0, atol=1e-6)
    assert a["optimizer"]["param_groups"][0]["lr"] == b["optimizer"]["param_groups"][0]["lr"]


def test_resume_refuses_another_label_spec_or_model(smoke_labelled, tmp_path, capsys):
    assert run(smoke_labelled, tmp_path, "--max-steps", "1", "--name", "r") == 0
    assert train.main(["--labels", "ec", "--data", str(smoke_labelled), "--out", str(tmp_path), "--name", "r",
                      "--backbone", "resnet34", "--resume", "--no-progress"]) == 2
    assert "cannot resume" in capsys.readouterr().err
    assert run(smoke_labelled, tmp_path, "--max-steps", "1", "--name", "r") == 2  # an existing run needs --resume
    assert "--resume" in capsys.readouterr().err


@pytest.mark.parametrize("extra,needle", [
    (["--labels", "zz"], "available: ['ds', 'ir', 'ss', 'ec', 'plan']"),
    (["--batch-size", "0"], "--batch-size 0 is out of range"),
    (["--lr", "5"], "--lr 5.0 is out of range"),
])
def test_bad_input_is_refused_before_training(smoke_labelled, tmp_path, capsys, extra, needle):
    argv = ["--labels", "ec", "--data", str(smoke_labelled), "--out", str(tmp_path), "--no-progress", *extra]
    assert train.main(argv) == 2
    assert needle in capsys.readouterr().err
    assert not any(tmp_path.rglob("*.pt"))


def test_version_without_labels_says_how_to_make_them(smoke_run, tmp_path, capsys):
    _, path = smoke_run
    assert run(path, tmp_path) == 2
    assert "make labels METHOD=ec" in capsys.readouterr().err


def test_corrupt_shard_is_named_and_no_checkpoint_is_half_written(smoke_labelled, tmp_path, capsys):
    copy = tmp_path / smoke_labelled.name
    shutil.copytree(smoke_labelled, copy)
    shard = open_version(copy).shard_files("train")[0]
    shard.write_bytes(shard.read_bytes()[:3000] + b"\x00garbage" * 200)
    relist(copy, f"shards/{shard.name}")  # past the size check: the streaming reader must catch it
    assert run(copy, tmp_path / "runs", "--max-steps", "3", "--name", "r") == 2
    err = capsys.readouterr().err
    assert shard.name in err
    assert not list((tmp_path / "runs").rglob("*.pt")) and not list((tmp_path / "runs").rglob(".*tmp*"))
    with pytest.raises(ShardError):
        next(batches(DataSpec(open_version(copy), label_index(open_version(copy), "ec"), "train", 2), 0))


def test_experiment_matrix_runs_label_depth_and_two_view_configurations(smoke_labelled, tmp_path):
    assert experiments.get_args_parser().parse_args([]).labels == "ds,ir,ss,ec,plan"  # the thesis's 4 methods and the plan
    out = tmp_path / "exp"
    assert experiments.main(["--data", str(smoke_labelled), "--labels", "ec,plan", "--two-view", "plan", "--backbone", "resnet18",
                             "--max-steps", "1", "--batch-size", "4", "--episodes", "1", "--steps", "2", "--eval-workers", "1",
                             "--out", str(out)]) == 0
    results = json.loads((out / "results.json").read_text())["results"]
    assert [(r["labels"], r["depth_head"], r["views"]) for r in results] == [
        ("ec", True, 1), ("ec", False, 1), ("plan", True, 1), ("plan", False, 1), ("plan", False, 2)]
    assert all(r["steps"] == 1 and "replay_model_gain" in r and "live_gain" in r for r in results)
    assert all(r["live_vs_parallax"]["n"] == 1 and "live_vs_oracle" in r for r in results)  # paired with the baselines' episodes
    text = (out / "results.md").read_text()
    assert "| ec | yes | 1 |" in text and "94.87 ± 3.96" in text and "1 optimiser steps per configuration" in text
    assert "| plan | no | 2 |" in text and (out / "plan-nodepth-2view" / "best.pt").is_file()
