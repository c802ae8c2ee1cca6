"""verify_version on copies of the real smoke version: clean, then one corruption at a time."""

import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import webdataset as wds

from datacards.verify import STAMP_FILE, verified_status, verify_version, write_stamp
from schemas.info import INFO_FILE, LABELS_FILE
from schemas.samples import read_samples
from schemas.tables import label_spec_table

pytestmark = pytest.mark.slow


@pytest.fixture
def version(smoke_copy):
    return smoke_copy


def problems_about(report, relative):
    return [p for p in report.problems if p.startswith(relative)]


def test_a_fresh_copy_verifies(version):
    report = verify_version(version)
    assert report.ok, report.problems
    assert report.checked["files"] >= 3 and report.checked["score_rows"] == 3 * 64
    assert report.checked["samples"] == report.checked["detected"] > 0


def test_a_flipped_byte_in_a_score_table_is_a_sha_mismatch(version):
    path = version / "scores" / "train-00000.parquet"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    report = verify_version(version)
    assert "scores/train-00000.parquet: sha256 mismatch (file changed since the sweep)" in report.problems


def test_a_deleted_shard_is_missing_and_its_cells_lack_samples(version):
    (version / "shards" / "train-000000.tar").unlink()
    report = verify_version(version)
    assert "shards/train-000000.tar: missing (listed in info.json)" in report.problems
    assert any("cells with a sample key but no sample in shards/train-*.tar" in p for p in problems_about(report, "scores/train-00000.parquet"))


def test_an_extra_sample_in_a_shard_is_named(version):
    path = version / "shards" / "val-000000.tar"
    samples = read_samples(path)
    extra = dict(samples[0], __key__="s000099_y00_x00")
    with wds.TarWriter(str(path), mtime=0.0) as sink:
        for sample in samples + [extra]:
            sink.write(sample)
    report = verify_version(version)
    about = problems_about(report, "shards/val-000000.tar")
    assert any("sha256 mismatch" in p for p in about)
    assert "shards/val-000000.tar: 1 extra samples with no score row keyed to them: s000099_y00_x00" in about
    assert f"shards/val-000000.tar: {len(samples) + 1} samples where info.json records {len(samples)}" in about


def test_a_duplicated_score_row_breaks_schema_and_scene_counts(version):
    path = version / "scores" / "train-00000.parquet"
    table = pq.read_table(path)
    pq.write_table(pa.concat_tables([table, table.slice(0, 1)]), path)
    report = verify_version(version)
    about = problems_about(report, "scores/train-00000.parquet")
    assert any("duplicate keys" in p for p in about)
    assert "scores/train-00000.parquet: 129 rows where info.json records 128" in about  # 2 train scenes of 8x8 cells
    assert any("sha256 mismatch" in p for p in about)
    assert any(p.startswith("scenes.parquet: 1 scenes whose score row count") for p in report.problems)


def test_label_rows_must_be_detected_cells(version):
    rows = []
    scores = pq.read_table(version / "scores" / "train-00000.parquet").to_pylist()
    undetected = next(r for r in scores if not r["detected"])
    label = {"h": [0.0, 1.0, 0.0], "v": [0.0, 1.0, 0.0]}
    rows.append({"scene_id": undetected["scene_id"], "gx": undetected["gx"], "gy": undetected["gy"],
                 "key": f"s{undetected['scene_id']:06d}_y{undetected['gy']:02d}_x{undetected['gx']:02d}", "m": label})
    rows.append({"scene_id": 500, "gx": 1, "gy": 1, "key": "s000500_y01_x01", "m": label})
    pq.write_table(label_spec_table(["m"]).from_rows(rows), version / LABELS_FILE)
    report = verify_version(version)
    assert f"{LABELS_FILE}: not listed in info.json files (added or left over after the sweep)" in report.problems
    assert f"{LABELS_FILE}: 1 label rows of cells without a sample: {rows[0]['key']}" in report.problems
    assert f"{LABELS_FILE}: 1 label rows of cells with no score row: s000500_y01_x01" in report.problems


def test_stamp_goes_never_yes_stale_and_failed(version):
    assert verified_status(version) == "never"
    write_stamp(version, verify_version(version))
    stamp = json.loads((version / STAMP_FILE).read_text())
    assert stamp["ok"] is True and stamp["problems"] == 0
    assert verified_status(version).startswith("yes (") and stamp["verified_at"][:10] in verified_status(version)
    info = json.loads((version / INFO_FILE).read_text())
    info["extra"]["touched"] = True
    (version / INFO_FILE).write_text(json.dumps(info))
    assert verified_status(version) == "stale"
    (version / "shards" / "val-000000.tar").unlink()
    write_stamp(version, verify_version(version))
    assert verified_status(version).startswith("FAILED (")


def test_a_missing_version_is_one_problem_and_gets_no_stamp(tmp_path):
    report = verify_version(tmp_path / "nothing")
    assert not report.ok and report.problems[0].startswith("info.json: ")
    assert write_stamp(tmp_path / "nothing", report) is None and not (tmp_path / "nothing").exists()
