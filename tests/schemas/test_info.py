import json

import pytest

from schemas.info import CODEBASE_VERSION, IN_PROGRESS_FILE, INFO_FILE, DatasetError, DatasetInfo, open_version


def make_info(**changes):
    fields = dict(codebase_version=CODEBASE_VERSION, name="t", version="v1.0.0-abcdef12", config={}, seed=0, assets={},
                  face_backend={}, grid={"cols": 20, "rows": 20}, splits={}, counts={}, quality={}, files=[], created_at="now", code_version="x")
    fields.update(changes)
    return DatasetInfo(**fields)


def test_round_trip():
    info = make_info(counts={"cells": 3})
    assert DatasetInfo.from_json(info.to_json(), "info.json") == info


def test_other_codebase_version_is_refused():
    text = make_info(codebase_version="v0.1").to_json()
    with pytest.raises(DatasetError, match="codebase_version 'v0.1'"):
        DatasetInfo.from_json(text, "info.json")


def test_unknown_and_missing_keys_are_listed():
    raw = json.loads(make_info().to_json())
    raw.pop("seed")
    raw["colour"] = 1
    with pytest.raises(DatasetError, match=r"missing keys \['seed'\], unknown keys \['colour'\]"):
        DatasetInfo.from_json(json.dumps(raw), "info.json")


def test_unfinished_or_missing_versions_are_refused(tmp_path):
    with pytest.raises(DatasetError, match="make dataset"):
        open_version(tmp_path / "nothing")
    version = tmp_path / "v1"
    version.mkdir()
    (version / INFO_FILE).write_text(make_info().to_json())
    assert open_version(version).info.name == "t"
    (version / IN_PROGRESS_FILE).write_text("{}")
    with pytest.raises(DatasetError, match="not finished; rerun"):
        open_version(version)
    (version / IN_PROGRESS_FILE).unlink()
    (version / INFO_FILE).write_text("{broken")
    with pytest.raises(DatasetError, match="not valid JSON"):
        open_version(version)
