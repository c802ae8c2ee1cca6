import json

import pytest

from schemas.info import (
    CODEBASE_VERSION,
    IN_PROGRESS_FILE,
    INFO_FILE,
    AssetsInfo,
    CountsInfo,
    DatasetError,
    DatasetInfo,
    FaceBackendInfo,
    GridInfo,
    HumansInfo,
    ObjectsInfo,
    SplitsInfo,
    open_version,
)

GRID = GridInfo(cols=20, rows=20, spacing=0.02, distance=2.0, aim="straight", axes="gx right, gy up", offset_h=[-0.01, 0.01],
                offset_v=[-0.01, 0.01])
ASSETS = AssetsInfo(HumansInfo(path="h", hash="0" * 64, count=2, source="anny", license="open: CC0", publishable=True, skipped=[]),
                    ObjectsInfo(path="o", hash="1" * 64, count=1, sources={}, items=[]))
FACE = FaceBackendInfo(name="dlib", detector="dlib HOG", upsample=0, alignment="5-point", embedding="dlib ResNet (128-d)",
                       embedding_runtime="torch", dlib_version="20.0", models={"embedding": "2" * 64})
SPLITS = SplitsInfo(humans={"train": [1], "val": [2]}, objects={"train": ["a"], "val": ["b"]}, identity_groups=[],
                    disjoint={"humans_disjoint": True}, duplicates={"groups": []})


def make_info(**changes):
    fields = dict(codebase_version=CODEBASE_VERSION, name="t", version="v1.0.0-abcdef12", config={}, seed=0, assets=ASSETS,
                  face_backend=FACE, grid=GRID, splits=SPLITS, counts=CountsInfo(scenes=1, cells=400, detected=200, shards=1), quality={}, files=[], created_at="now", code_version="x")
    fields.update(changes)
    return DatasetInfo(**fields)


def test_round_trip():
    info = make_info(counts=CountsInfo(scenes=2, cells=3, detected=1, shards=1, scenes_by_split={"train": 1, "val": 1}))
    assert DatasetInfo.from_json(info.to_json(), "info.json") == info
    assert json.loads(info.to_json())["counts"] == {"scenes": 2, "cells": 3, "detected": 1, "shards": 1, "scenes_train": 1, "scenes_val": 1}


@pytest.mark.parametrize("section, edit, needle", [
    ("grid", lambda g: g.pop("spacing"), r"grid lacks keys \['spacing'\]"),
    ("grid", lambda g: g.update(zoom=2), r"grid .* unknown keys \['zoom'\]"),
    ("counts", lambda c: c.pop("shards"), r"counts lacks keys \['shards'\]"),
    ("assets", lambda a: a["humans"].pop("license"), r"assets.humans lacks keys \['license'\]"),
    ("assets", lambda a: a.update(humans=[]), r"assets.humans is not an object"),
    ("counts", lambda c: c.update(scenes_holdout=3), r"counts has unknown keys \['scenes_holdout'\]"),
    ("splits", lambda s: s.pop("disjoint"), r"splits lacks keys \['disjoint'\]"),
    ("face_backend", lambda f: f.update(gpu=True), r"face_backend .* unknown keys \['gpu'\]"),
])
def test_a_typed_section_with_missing_or_unknown_keys_is_named(section, edit, needle):
    raw = json.loads(make_info().to_json())
    edit(raw[section])
    with pytest.raises(DatasetError, match=needle):
        DatasetInfo.from_json(json.dumps(raw), "info.json")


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
