"""face.undetected_crops: the sweep also stores crops of cells without a detection (opt-in)."""

import json

import pytest

from datacards.verify import verify_version
from pipelines.cli import main as sweep
from pipelines.config import load_config
from pipelines.dataset import resolve_inputs
from schemas.info import open_version
from schemas.samples import decode_depth, decode_face, read_samples
from schemas.tables import SCORES, read_table
from tests.conftest import SMOKE

pytestmark = pytest.mark.slow
OPT_IN = "face.undetected_crops=true"


def test_the_option_is_a_new_version_and_leaving_it_off_keeps_the_old_ids():
    plain, opted = resolve_inputs(load_config(SMOKE)), resolve_inputs(load_config(SMOKE, [OPT_IN]))
    assert plain.version_id == "v1.0.0-4c285529" and opted.version_id != plain.version_id
    assert "undetected_crops" not in load_config(SMOKE).recipe()["face"]


def test_undetected_cells_get_a_key_and_a_sample_flagged_undetected(tmp_path, smoke_run):
    _, plain = smoke_run
    assert sweep(["--config", str(SMOKE), "--out", str(tmp_path), "--workers", "2", "--no-progress", "--set", OPT_IN]) == 0
    version = open_version(tmp_path / "smoke" / "latest")
    scores = [row for path in version.scores_files() for row in read_table(path, SCORES).to_pylist()]
    samples = {s["__key__"]: s for path in version.shard_files() for s in read_samples(path)}
    keyed = [r for r in scores if r["key"] is not None]
    undetected = [r for r in keyed if not r["detected"]]
    assert undetected and len(samples) == len(keyed)
    assert all(r["key"] for r in scores if r["detected"])  # every detected cell still has its sample
    for row in undetected[:20]:
        sample = samples[row["key"]]
        assert json.loads(sample["json"])["detected"] is False
        assert decode_face(sample["face.jpg"]).shape == (160, 128, 3) and decode_depth(sample["depth.png"]).shape == (160, 128)
    # the detected cells are those of the plain sweep, with the same crops
    plain_samples = {s["__key__"]: s for path in open_version(plain).shard_files() for s in read_samples(path)}
    assert {k for k, s in samples.items() if json.loads(s["json"])["detected"]} == set(plain_samples)
    report = verify_version(version.path)
    assert report.ok, report.problems
