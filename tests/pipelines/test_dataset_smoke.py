"""End to end on the smoke config: real MuJoCo, real dlib, real files."""

import io
import json

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
from PIL import Image

from core.files import sha256_file
from pipelines import engine
from pipelines.cli import main
from schemas.info import IN_PROGRESS_FILE, DatasetError, open_version
from schemas.samples import read_samples
from schemas.tables import SCENES, SCORES, read_table
from tests.conftest import SMOKE

pytestmark = pytest.mark.slow


def load_scores(version):
    return pa.concat_tables([read_table(p, SCORES) for p in version.scores_files()])


def test_every_cell_is_a_row_and_every_detected_cell_one_sample(smoke_run):
    _, path = smoke_run
    version = open_version(path)
    scores = load_scores(version)
    assert scores.num_rows == 3 * 64  # undetected cells are rows too
    detected = scores.filter(scores.column("detected"))
    assert 0 < detected.num_rows < scores.num_rows or detected.num_rows == scores.num_rows
    keys = [s["__key__"] for shard in version.shard_files() for s in read_samples(shard)]
    assert sorted(keys) == sorted(detected.column("key").to_pylist())
    assert len(keys) == len(set(keys))
    undetected = scores.filter(pc.invert(scores.column("detected")))
    assert all(v is None for v in undetected.column("score").to_pylist())
    assert all(v is None for v in undetected.column("key").to_pylist())
    assert all(0.0 <= v <= 1.0 for v in scores.column("occlusion").to_pylist())


def test_shard_members_decode_and_match_the_score_rows(smoke_run):
    _, path = smoke_run
    version = open_version(path)
    rows = {r["key"]: r for r in load_scores(version).to_pylist() if r["key"]}
    shard = version.shard_files("train")[0]
    for sample in read_samples(shard)[:5]:
        assert set(sample) == {"__key__", "face.jpg", "depth.png", "json"}
        face = Image.open(io.BytesIO(sample["face.jpg"]))
        depth = np.asarray(Image.open(io.BytesIO(sample["depth.png"])))
        assert face.size == (128, 160) and depth.shape == (160, 128) and depth.dtype == np.uint16
        assert 1500 < np.median(depth) < 2500  # the face is about 2 m away, in millimetres
        assert json.loads(sample["json"]) == rows[sample["__key__"]]


def test_info_json_records_provenance_quality_and_files(smoke_run):
    _, path = smoke_run
    info = open_version(path).info
    assert info.version.startswith("v1.1.0-") and path.name == info.version
    assert info.splits.disjoint == {"humans_disjoint": True, "identities_disjoint": True, "objects_disjoint": True}
    assert info.counts.scenes == 3 and info.counts.cells == 3 * 64
    assert set(info.face_backend.models) == {"landmarks", "embedding"}
    assert list(info.quality.splits) == ["overall", "train", "val"] and info.quality.overall.cells == 3 * 64
    assert set(info.quality.goals) == {"spearman_score_occlusion", "rank1_unoccluded"}
    for entry in info.files:  # a shard's sample count is its distinct keys
        if entry.path.endswith(".tar"):
            assert entry.samples == len({s["__key__"] for s in read_samples(path / entry.path)})
    for entry in info.files:
        assert sha256_file(path / entry.path) == entry.sha256
    scenes = read_table(path / "scenes.parquet", SCENES)
    assert scenes.column("split").to_pylist() == ["train", "train", "val"]
    assert not (path / ".work").exists() and not (path / IN_PROGRESS_FILE).exists()


def test_rerun_of_a_finished_version_is_a_no_op(smoke_run, capsys):
    out, path = smoke_run
    before = {p: p.stat().st_mtime_ns for p in path.rglob("*") if p.is_file()}
    assert main(["--config", str(SMOKE), "--out", str(out), "--no-progress"]) == 0
    assert "already complete" in capsys.readouterr().out
    assert before == {p: p.stat().st_mtime_ns for p in path.rglob("*") if p.is_file()}


def test_interrupted_sweep_is_refused_then_resumes_to_identical_files(smoke_run, tmp_path, monkeypatch):
    _, reference = smoke_run
    real_run_scene = engine._run_scene
    calls = []

    def crash_on_second(plan):
        calls.append(plan.scene_id)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_run_scene(plan)

    monkeypatch.setattr(engine, "_run_scene", crash_on_second)
    argv = ["--config", str(SMOKE), "--out", str(tmp_path), "--workers", "1", "--no-progress"]
    assert main(argv) == 130
    partial = tmp_path / "smoke" / reference.name
    with pytest.raises(DatasetError, match="not finished"):
        open_version(partial)
    monkeypatch.setattr(engine, "_run_scene", real_run_scene)
    assert main(argv) == 0
    resumed = open_version(partial)
    # same config, other worker count, interrupted: byte-identical tables and shards
    for entry in open_version(reference).info.files:
        assert sha256_file(resumed.path / entry.path) == entry.sha256, entry.path


@pytest.mark.xdist_group("ray")  # a local Ray instance would join another test's cluster
def test_ray_engine_writes_the_same_version(smoke_run, tmp_path):
    _, reference = smoke_run
    assert main(["--config", str(SMOKE), "--out", str(tmp_path), "--engine", "ray", "--workers", "2", "--no-progress"]) == 0
    version = open_version(tmp_path / "smoke" / reference.name)
    for entry in open_version(reference).info.files:
        assert sha256_file(version.path / entry.path) == entry.sha256, entry.path
