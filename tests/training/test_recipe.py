"""`make policy` (training/recipe.py) on the smoke version: stages skipped when done, resumed on rerun."""

import json
import shutil

import pytest

from training import recipe
from training.recipe import RECIPES

pytestmark = pytest.mark.slow


def test_the_cpu_recipe_runs_every_stage_and_a_rerun_resumes(smoke_labelled, tmp_path, capsys):
    root = tmp_path / "data" / "smoke"
    shutil.copytree(smoke_labelled, root / smoke_labelled.name)
    (root / "latest").symlink_to(smoke_labelled.name)
    argv = ["--recipe", "cpu", "--config", "configs/smoke.toml", "--out", str(tmp_path / "data"), "--runs", str(tmp_path / "runs"),
            "--epochs", "1", "--episodes", "1"]
    assert recipe.main(argv) == 0
    run = tmp_path / "runs" / "policy"
    cost = json.loads((run / "cost.json").read_text())
    assert set(cost["stages"]) == {"train", "replay", "live"}  # the version and its labels were there already
    assert cost["settings"]["backbone"] == RECIPES["cpu"].backbone and cost["settings"]["input_size"] == [80, 64]
    for path in ("best.pt", "metrics.jsonl", "replay/summary.json", "replay/results.md", "eval/summary.json"):
        assert (run / path).is_file(), path
    assert "parallax" in json.loads((run / "eval" / "summary.json").read_text())["policies"]
    assert recipe.main(argv) == 0  # a rerun resumes the finished run instead of refusing it
    assert "resumed" in capsys.readouterr().out


def test_a_bad_config_is_one_error_line(tmp_path, capsys):
    assert recipe.main(["--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_the_default_trial_recipe_trains_replays_and_flies_and_a_rerun_keeps_the_net(smoke_run, tmp_path, capsys):
    out, version = smoke_run
    argv = ["--config", "configs/smoke.toml", "--out", str(out), "--runs", str(tmp_path / "runs"),
            "--epochs", "1", "--episodes", "1"]
    assert recipe.main(argv) == 0
    run = tmp_path / "runs" / "policy"
    cost = json.loads((run / "cost.json").read_text())
    assert set(cost["stages"]) == {"train", "live"} and cost["settings"]["target"] == RECIPES["trial"].target
    trial = json.loads((run / "trial.json").read_text())
    assert trial["dataset"] == version.name and trial["iterations"][0]["interior_detected"]["walks"] > 0
    assert json.loads((run / "eval" / "summary.json").read_text())["label_column"] == "trial:move"
    capsys.readouterr()
    assert recipe.main(argv + ["--no-live"]) == 0
    assert "is there" in capsys.readouterr().out
    assert recipe.main(argv + ["--labels", "ec"]) == 2
    assert "takes no --labels" in capsys.readouterr().err
