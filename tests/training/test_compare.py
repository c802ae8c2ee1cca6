"""activeface-compare: policies from separate evaluations of the same episodes, paired; seeds pooled."""

import json

import numpy as np
import pytest

from schemas.tables import EPISODES, write_table
from training.compare import main


def evaluation(folder, finals: dict[str, list[float]], start: list[float], **meta):
    """An evaluation folder as activeface-eval writes it: episodes.parquet (2 steps) and summary.json."""
    rows = []
    for policy, scores in finals.items():
        for episode, (first, last) in enumerate(zip(start, scores)):
            for step, score in ((0, first), (1, last)):
                rows.append({"episode": episode, "policy": policy, "step": step, "seed": episode, "start_redraws": 0, "human_id": 1,
                             "scenario": "indoor", "face_lost": score == 0, "offset_h": 0.0, "offset_v": 0.0, "cam_x": 0.0,
                             "cam_y": 0.0, "cam_z": 0.0, "occlusion": 0.0, "detected": score > 0, "score": score,
                             "true_score": score, "correct": True})
    folder.mkdir(parents=True)
    write_table(EPISODES.from_rows(rows), folder / "episodes.parquet", EPISODES)
    summary = {"dataset": "v1", "seed": 0, "start": "center", "steps": 1, "episodes": len(start), "scenario": "indoor",
               "step_size": 0.02, **meta}
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


START = [0.7, 0.72, 0.68, 0.75]


def test_models_from_other_runs_are_paired_with_the_baselines_and_seeds_pooled(tmp_path, capsys):
    base = evaluation(tmp_path / "base", {"stay": START, "parallax": [0.8, 0.82, 0.78, 0.85]}, START)
    a = evaluation(tmp_path / "a", {"model": [0.82, 0.84, 0.8, 0.87], "stay": START}, START)
    b = evaluation(tmp_path / "b", {"model": [0.84, 0.82, 0.82, 0.86], "stay": START}, START)
    out = tmp_path / "out"
    assert main([str(base), f"m0={a}:model", f"m1={b}:model", "--seeds", "m=m0,m1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["final_score"]["m"] == pytest.approx(np.mean([[0.82, 0.84, 0.8, 0.87], [0.84, 0.82, 0.82, 0.86]]))
    assert summary["paired"]["m0"]["parallax"]["mean"] == pytest.approx(0.02)
    assert summary["seeds"]["m"]["members"] == ["m0", "m1"] and summary["seeds"]["m"]["sd"] > 0
    assert "## m: 2 seeds" in (out / "results.md").read_text()


@pytest.mark.parametrize("change,needle", [
    ({"meta": {"seed": 1}}, "flew other episodes.*seed 1"),
    ({"start": [0.1, 0.72, 0.68, 0.75]}, "start their episodes from other views"),
    ({"stay": [0.7, 0.72, 0.68, 0.5]}, "policy 'stay' scores differently"),
])
def test_other_episodes_are_refused(tmp_path, change, needle, capsys):
    base = evaluation(tmp_path / "base", {"stay": START}, START)
    other = evaluation(tmp_path / "other", {"model": [0.8] * 4, "stay": change.get("stay", START)}, change.get("start", START),
                       **change.get("meta", {}))
    assert main([str(base), str(other), "--out", str(tmp_path / "out")]) == 2
    assert needle.split(".*")[0] in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_bad_arguments_name_the_fix(tmp_path, capsys):
    base = evaluation(tmp_path / "base", {"stay": START}, START)
    assert main([f"m={base}", "--out", str(tmp_path / "o")]) == 2
    assert "NAME=DIR:POLICY" in capsys.readouterr().err
    assert main([f"m={base}:model", "--out", str(tmp_path / "o")]) == 2
    assert "no policy 'model'" in capsys.readouterr().err
    assert main([str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")]) == 2
    assert "episodes.parquet is missing" in capsys.readouterr().err
    assert main([str(base), "--seeds", "m=stay", "--out", str(tmp_path / "o")]) == 2
    assert "at least two" in capsys.readouterr().err
