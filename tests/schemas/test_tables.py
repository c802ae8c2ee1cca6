import math

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from schemas.tables import SCENES, SCORES, TABLES, SchemaError, read_table, write_table


def score_row(**changes):
    row = {
        "scene_id": 0, "gx": 1, "gy": 2, "cam_x": 2.1, "cam_y": 0.01, "cam_z": 1.6, "offset_h": 0.01, "offset_v": 0.0,
        "detected": True, "det_confidence": 1.2, "box_x0": 10, "box_y0": 20, "box_x1": 100, "box_y1": 110,
        "score": 0.8, "distance": 0.22, "nearest_id": 3, "true_distance": 0.22, "true_score": 0.8, "correct": True,
        "occlusion": 0.1, "face_pixels": 8000, "key": "s000000_y02_x01",
    }
    row.update(changes)
    return row


def undetected_row(**changes):
    row = score_row(detected=False, det_confidence=None, box_x0=None, box_y0=None, box_x1=None, box_y1=None, score=None,
                    distance=None, nearest_id=None, true_distance=None, true_score=None, correct=None, key=None)
    row.update(changes)
    return row


def scene_row(**changes):
    row = {
        "scene_id": 0, "split": "train", "scenario": "indoor", "human_id": 3, "identity": 3,
        "occluders": [{"object_id": "proc-box-00", "position": [1.0, 0.0, 1.5], "quaternion": [1.0, 0, 0, 0], "scale": 1.0}],
        "human_position": [0.0, 0.0, 0.0], "human_yaw_deg": 5.0, "face_center": [0.1, 0.0, 1.6], "target_occlusion": 0.3,
        "center_occlusion": 0.29, "grid_cols": 6, "grid_rows": 6, "grid_spacing": 0.02, "grid_distance": 2.0, "seed": 123,
    }
    row.update(changes)
    return row


def test_every_column_has_a_doc_and_names_are_unique():
    for spec in TABLES.values():
        assert len(set(spec.names)) == len(spec.names)
        assert all(c.doc for c in spec.columns)


def test_scores_round_trip(tmp_path):
    table = SCORES.from_rows([score_row(), undetected_row(gx=2)])
    path = write_table(table, tmp_path / "scores.parquet", SCORES, metadata={"note": "x"})
    back = read_table(path, SCORES)
    assert back.replace_schema_metadata(None).equals(table)
    assert back.schema.metadata[b"note"] == b"x"
    assert back.column("score").to_pylist()[1] is None  # undetected cells keep null scores


def test_scenes_round_trip(tmp_path):
    table = SCENES.from_rows([scene_row(), scene_row(scene_id=1, occluders=[])])
    back = read_table(write_table(table, tmp_path / "scenes.parquet", SCENES), SCENES)
    assert back.column("occluders").to_pylist()[0][0]["object_id"] == "proc-box-00"
    assert back.column("face_center").type == pa.list_(pa.float32(), 3)


@pytest.mark.parametrize(
    "rows,needle",
    [
        ([score_row(score=math.nan)], "NaN"),
        ([score_row(score=1.5)], "'score' has values"),
        ([score_row(occlusion=-0.1)], "'occlusion'"),
        ([score_row(), score_row()], "duplicate keys"),
        ([score_row(occlusion=None)], "'occlusion' has 1 nulls"),
    ],
)
def test_bad_values_are_refused_with_the_column_named(rows, needle):
    with pytest.raises(SchemaError, match=needle):
        SCORES.from_rows(rows)


def test_missing_column_and_wrong_type(tmp_path):
    table = SCORES.from_rows([score_row()])
    with pytest.raises(SchemaError, match=r"missing \['key'\]"):
        SCORES.validate(table.drop_columns(["key"]), "x.parquet")
    wrong = table.set_column(table.schema.get_field_index("gx"), "gx", pa.array([1], pa.int64()))
    with pytest.raises(SchemaError, match="'gx' has type int64"):
        SCORES.validate(wrong, "x.parquet")


def test_row_with_unknown_key_is_refused():
    with pytest.raises(SchemaError, match="unknown columns"):
        SCORES.from_rows([{**score_row(), "extra": 1}])


def test_failed_write_leaves_the_existing_file_intact(tmp_path):
    path = write_table(SCORES.from_rows([score_row()]), tmp_path / "s.parquet", SCORES)
    before = path.read_bytes()
    bad = pq.read_table(path).drop_columns(["key"])
    with pytest.raises(SchemaError):
        write_table(bad, path, SCORES)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.parquet"]


def test_corrupt_and_missing_files_are_named(tmp_path):
    path = tmp_path / "s.parquet"
    write_table(SCORES.from_rows([score_row()]), path, SCORES)
    path.write_bytes(path.read_bytes()[:50])
    with pytest.raises(SchemaError, match="s.parquet.*corrupt"):
        read_table(path, SCORES)
    with pytest.raises(SchemaError, match="missing scores table"):
        read_table(tmp_path / "gone.parquet", SCORES)


def test_label_columns_with_null_rows_survive_a_parquet_round_trip(tmp_path):
    import numpy as np

    from schemas.tables import label_spec_table, label_vectors

    spec = label_spec_table(["ds"])
    rows = [{"scene_id": 0, "gx": gx, "gy": 0, "key": f"s000000_y00_x{gx:02d}",
             "ds": None if gx == 1 else {"h": [0.0, 0.0, 1.0], "v": [0.25, 0.0, 0.75]}} for gx in range(3)]
    back = read_table(write_table(spec.from_rows(rows), tmp_path / "labels.parquet", spec), spec)
    probs, valid = label_vectors(back.column("ds"), "v")
    assert valid.tolist() == [True, False, True]
    assert probs[2].tolist() == [0.25, 0.0, 0.75] and np.isnan(probs[1]).all()
    bad = [dict(rows[0], ds={"h": [0.5, 0.0, 0.6], "v": [0.0, 1.0, 0.0]})]
    with pytest.raises(SchemaError, match="not probability distributions"):
        spec.from_rows(bad)
