"""Rerun recordings, read back with Rerun's own reader: an evaluation's episodes (camera, frames, crops, score and
detection per step, every policy its own entity), replay's walks and a version's scenes; without rerun-sdk,
one error line before any work."""

from __future__ import annotations

import json
import shutil
import sys

import numpy as np

from core.recordings import camera_axes, read_entities

POLICY_ENTITIES = {"camera", "camera/image", "face", "depth", "score", "true_score", "detected", "move"}


def test_an_evaluation_records_every_episode_policy_and_step(smoke_run, tmp_path):
    from training.evaluate import main

    _, version = smoke_run
    out = tmp_path / "eval"
    assert main(["--data", str(version), "--policies", "stay,parallax", "--episodes", "3", "--steps", "3", "--rerun", "2",
                 "--workers", "2", "--out", str(out), "--no-progress"]) == 0
    entities = read_entities(out / "episodes.rrd")
    for episode in ("episode-0000", "episode-0001"):
        assert f"/{episode}/world/face" in entities and entities[f"/{episode}/world/face"] == set()  # static boxes
        for policy in ("stay", "parallax"):
            for name in POLICY_ENTITIES:
                assert entities[f"/{episode}/{policy}/{name}"] == {0, 1, 2, 3}, (episode, policy, name)
    assert not any(e.startswith("/episode-0002") for e in entities)  # only the first --rerun episodes
    assert not (out / ".rerun-parts").exists()  # the workers' parts are merged and gone
    assert json.loads((out / "summary.json").read_text())["rerun"] == {"episodes": 2, "file": "episodes.rrd"}
    assert "(episodes.rrd)" in (out / "results.md").read_text()


def test_replay_records_the_walks_and_the_card_records_the_scenes(smoke_labelled, tmp_path):
    from datacards.cli import main as card
    from datacards.verify import verify_version
    from training.replay import main as replay

    version = tmp_path / smoke_labelled.name
    shutil.copytree(smoke_labelled, version)
    out = tmp_path / "replay"
    assert replay(["--data", str(version), "--policies", "stay,parallax", "--steps", "4", "--rerun", "1", "--out", str(out),
                   "--no-progress"]) == 0
    walks = read_entities(out / "walks.rrd")
    scene = next(e.split("/")[1] for e in walks if e.startswith("/scene-"))
    assert walks[f"/{scene}/grid"] == set()  # the score grid: static
    for policy in ("stay", "parallax"):
        assert walks[f"/{scene}/{policy}/score"] == set(range(5)) and walks[f"/{scene}/grid/{policy}"] == set(range(5))
    assert f"/{scene}/grid/labels" in walks  # the plan column's moves as arrows
    assert card(["rerun", "--data", str(version), "--scenes", "1"]) == 0
    scenes = read_entities(version / "scenes.rrd")
    columns = json.loads((version / "info.json").read_text())["labels"]
    grids = sorted(e for e in scenes if e.endswith("/grid"))
    assert len(grids) == 2  # one scene per split of the smoke version
    assert all(f"{g}/{c}" in scenes for g in grids for c in columns)  # every label column's moves
    assert verify_version(version).problems == []  # the recording beside the card is the version's own file


def test_without_rerun_sdk_the_flag_is_one_error_line_and_nothing_is_written(smoke_run, tmp_path, monkeypatch, capsys):
    from training.evaluate import main

    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun now raises ImportError
    _, version = smoke_run
    out = tmp_path / "eval"
    assert main(["--data", str(version), "--policies", "stay", "--episodes", "1", "--rerun", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --rerun needs rerun-sdk") and "pip install" in err[0]
    assert not out.exists()


def test_the_camera_looks_along_its_forward_with_the_image_rows_going_down():
    axes = camera_axes(np.array([-1.0, 0.2, 0.1]))
    assert np.allclose(axes.T @ axes, np.eye(3))  # a rotation
    assert np.allclose(axes[:, 2], np.array([-1.0, 0.2, 0.1]) / np.linalg.norm([-1.0, 0.2, 0.1]))  # z: forward
    assert axes[2, 1] < 0  # y (image rows) points down in the world
