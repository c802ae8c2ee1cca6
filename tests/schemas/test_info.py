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
    QualityGoal,
    QualityInfo,
    SplitQuality,
    SplitsInfo,
    open_version,
)

GRID = GridInfo(cols=20, rows=20, spacing=0.02, distance=2.0, aim="straight", axes="gx right, gy up", offset_h=[-0.01, 0.01],
                offset_v=[-0.01, 0.01])
ASSETS = AssetsInfo(HumansInfo(path="h", hash="0" * 64, count=2, source="anny", license="open: CC0", publishable=True, skipped=[]),
                    ObjectsInfo(path="o", hash="1" * 64, count=1, sources={}, items=[]))
FACE = FaceBackendInfo(name="dlib", detector="dlib HOG", upsample=0, alignment="5-point", embedding="dlib ResNet (128-d)",
                       embedding_runtime="torch", dlib_version="20.0", models={"embedding": "2" * 64})
def quality(detection_rate=0.5, rank1=1.0) -> QualityInfo:
    row = SplitQuality(cells=400, detected=int(400 * detection_rate), detection_rate=detection_rate, spearman_score_occlusion=-0.8,
                       rank1_unoccluded=rank1, rank1_all=rank1, unoccluded_detected_cells=10, mean_score_unoccluded=0.9,
                       mean_score_occluded=None, detection_by_occlusion={"0.00-0.05": 1.0})
    return QualityInfo({"overall": row, "train": row}, {"rank1_unoccluded": QualityGoal(">= 0.95", rank1, rank1 >= 0.95)})


SPLITS = SplitsInfo(humans={"train": [1], "val": [2]}, objects={"train": ["a"], "val": ["b"]}, identity_groups=[],
                    disjoint={"humans_disjoint": True}, duplicates={"groups": []})


def make_info(**changes):
    fields = dict(codebase_version=CODEBASE_VERSION, name="t", version="v1.0.0-abcdef12", config={}, seed=0, assets=ASSETS,
                  face_backend=FACE, grid=GRID, splits=SPLITS, counts=CountsInfo(scenes=1, cells=400, detected=200, shards=1), quality=quality(), files=[], created_at="now", code_version="x")
    fields.update(changes)
    return DatasetInfo(**fields)


def test_round_trip():
    info = make_info(counts=CountsInfo(scenes=2, cells=3, detected=1, shards=1, scenes_by_split={"train": 1, "val": 1}))
    assert DatasetInfo.from_json(info.to_json(), "info.json") == info
    assert json.loads(info.to_json())["counts"] == {"scenes": 2, "cells": 3, "detected": 1, "shards": 1, "scenes_train": 1, "scenes_val": 1}


def test_the_quality_section_reads_the_realism_report_as_the_sweep_writes_it():
    from pipelines.quality import realism_report
    from schemas.tables import SCENES, SCORES
    from tests.schemas.test_tables import scene_row, score_row

    scenes = SCENES.from_rows([scene_row(scene_id=0, split="train"), scene_row(scene_id=1, split="val")])
    scores = SCORES.from_rows([score_row(scene_id=i % 2, gx=i, gy=0, occlusion=0.1 * i, score=0.9 - 0.1 * i) for i in range(6)])
    report = realism_report(scores, scenes)
    typed = QualityInfo.from_dict(report, "report")
    assert typed.to_dict() == report and list(typed.splits)[0] == "overall" and typed.overall.cells == 6
    assert DatasetInfo.from_json(make_info(quality=typed).to_json(), "info.json").quality == typed


@pytest.mark.parametrize("section, edit, needle", [
    ("grid", lambda g: g.pop("spacing"), r"grid lacks keys \['spacing'\]"),
    ("grid", lambda g: g.update(zoom=2), r"grid .* unknown keys \['zoom'\]"),
    ("counts", lambda c: c.pop("shards"), r"counts lacks keys \['shards'\]"),
    ("assets", lambda a: a["humans"].pop("license"), r"assets.humans lacks keys \['license'\]"),
    ("assets", lambda a: a.update(humans=[]), r"assets.humans is not an object"),
    ("counts", lambda c: c.update(scenes_holdout=3), r"counts has unknown keys \['scenes_holdout'\]"),
    ("splits", lambda s: s.pop("disjoint"), r"splits lacks keys \['disjoint'\]"),
    ("face_backend", lambda f: f.update(gpu=True), r"face_backend .* unknown keys \['gpu'\]"),
    ("quality", lambda q: q["train"].pop("rank1_all"), r"quality.train lacks keys \['rank1_all'\]"),
    ("quality", lambda q: q.update(holdout={}), r"quality .* not \['holdout'\]"),
    ("labels", lambda f: f.update(ds={"spec": {}, "hash": "h", "rows": 1, "class_balance": {}}), r"labels.ds lacks keys \['scores_hash'\]"),
    ("files", lambda f: f.append({"path": "a.parquet", "sha256": "0" * 64, "bytes": 1, "zoom": 1}),
     r"files entry 'a.parquet' has unknown keys \['zoom'\]"),
    ("quality", lambda q: q["goals"]["rank1_unoccluded"].pop("met"), r"quality.goals.rank1_unoccluded lacks keys \['met'\]"),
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
