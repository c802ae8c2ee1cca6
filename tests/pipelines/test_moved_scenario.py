"""A version carries its scenario pack: swept with a user's pack file, every later stage works once the file is gone."""

import json
import shutil

import pytest

from tests.conftest import REPO, SMOKE

pytestmark = pytest.mark.slow


def test_every_stage_runs_on_a_version_whose_scenario_file_was_moved_away(tmp_path):
    from datacards.cli import main as card
    from labelers.cli import main as labels
    from pipelines.cli import main as sweep
    from pipelines.config import config_from_dict
    from pipelines.resolved import version_scenario
    from schemas.info import open_version
    from training.evaluate import main as evaluate
    from training.replay import main as replay
    from training.trial.__main__ import main as trial

    packs = tmp_path / "my-packs"
    packs.mkdir()
    pack_file = packs / "my_room.toml"
    text = (REPO / "configs" / "scenarios" / "indoor.toml").read_text().replace('name = "indoor"', 'name = "my_room"')
    pack_file.write_text(text.replace("distance_range = [0.4, 1.2]", "distance_range = [0.5, 1.1]"))
    out = tmp_path / "data"
    assert sweep(["--config", str(SMOKE), "--out", str(out), "--workers", "2", "--no-progress", "--set",
                  f'scene.scenario="{pack_file}"', "--set", "splits.train_scenes=1"]) == 0
    version = (out / "smoke" / "latest").resolve()
    shutil.rmtree(packs)  # as on another machine, or for a downloaded version

    info = open_version(version).info
    assert info.scenario.name == "my_room" and info.scenario.pack["distance_range"] == [0.5, 1.1]
    assert version_scenario(info).distance_range == (0.5, 1.1)
    assert config_from_dict(info.config).scene.scenario == str(pack_file)  # a stored config opens without its file

    assert card(["verify", "--data", str(version)]) == 0
    assert labels(["--data", str(version), "--method", "ec", "--no-figures"]) == 0
    assert card(["card", "--data", str(version), "--no-figures"]) == 0
    assert replay(["--data", str(version), "--out", str(tmp_path / "replay"), "--no-progress"]) == 0
    assert trial(["--data", str(version), "--size", "32x24", "--width", "8", "--epochs", "1", "--workers", "0", "--threads", "1",
                  "--matrix", "", "--no-progress", "--out", str(tmp_path / "trial")]) == 0
    flown = tmp_path / "eval"
    assert evaluate(["--data", str(version), "--policies", "stay,parallax", "--episodes", "1", "--steps", "2", "--workers", "1",
                     "--out", str(flown), "--no-progress"]) == 0
    summary = json.loads(next(flown.rglob("summary.json")).read_text())
    assert "my_room" in json.dumps(summary)
    assert evaluate(["--checkpoint", str(tmp_path / "trial" / "trial.pt"), "--episodes", "1", "--steps", "2", "--workers", "1",
                     "--scenario", "indoor", "--out", str(tmp_path / "eval-indoor"), "--no-progress"]) == 0  # --scenario still overrides


def test_a_recorded_pack_that_does_not_match_its_hash_is_refused(smoke_copy):
    from pipelines.resolved import version_scenario
    from schemas.info import DatasetError, open_version

    path = smoke_copy / "info.json"
    raw = json.loads(path.read_text())
    assert raw["scenario"]["name"] == "indoor" and len(raw["scenario"]["hash"]) == 16
    raw["scenario"]["pack"]["occluders"] = 3
    path.write_text(json.dumps(raw))
    with pytest.raises(DatasetError, match="does not match its hash"):
        version_scenario(open_version(smoke_copy, check_files=False).info)
