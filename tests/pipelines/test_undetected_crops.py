"""face.undetected_crops: the sweep also stores crops of cells without a detection (opt-in)."""

import json

import pytest

from datacards.verify import verify_version
from labelers.store import read_labels
from pipelines.cli import main as sweep
from pipelines.config import load_config
from pipelines.dataset import resolve_inputs
from schemas.info import open_version
from schemas.samples import decode_depth, decode_face, read_samples
from schemas.tables import SCORES, read_table
from tests.conftest import REPO, SMOKE

pytestmark = pytest.mark.slow
OPT_IN = "face.undetected_crops=true"


def test_the_option_is_a_new_version_and_leaving_it_off_keeps_the_old_ids():
    v1_0 = 'dataset.version="1.0.0"'
    plain, opted = resolve_inputs(load_config(SMOKE, [v1_0])), resolve_inputs(load_config(SMOKE, [v1_0, OPT_IN]))
    assert plain.version_id == "v1.0.0-4f7b5ef9" and opted.version_id != plain.version_id
    from pipelines.resolved import resolve_scenario

    config = load_config(SMOKE)
    assert "undetected_crops" not in config.recipe(resolve_scenario(config))["face"]


@pytest.fixture(scope="module")
def opted(tmp_path_factory):
    out = tmp_path_factory.mktemp("undetected")
    assert sweep(["--config", str(SMOKE), "--out", str(out), "--workers", "2", "--no-progress", "--set", OPT_IN]) == 0
    return (out / "smoke" / "latest").resolve()


def test_undetected_cells_get_a_key_and_a_sample_flagged_undetected(opted, smoke_run):
    _, plain = smoke_run
    version = open_version(opted)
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


def test_lost_face_labels_train_a_model_that_acts_on_lost_faces(opted, smoke_copy, tmp_path, capsys):
    import shutil

    from labelers.cli import main as labels
    from training import evaluate, train

    lost = str(REPO / "configs" / "labels" / "ec_lost.toml")
    assert labels(["--data", str(smoke_copy), "--spec", lost, "--no-figures"]) == 2  # no crops for undetected cells there
    assert "face.undetected_crops" in capsys.readouterr().err
    copy = tmp_path / "opted"
    shutil.copytree(opted, copy)
    assert labels(["--data", str(copy), "--method", "ec", "--spec", lost, "--no-figures"]) == 0
    version = open_version(copy)
    table, _ = read_labels(version)
    undetected = {r["key"] for path in version.scores_files() for r in read_table(path, SCORES).to_pylist()
                  if r["key"] and not r["detected"]}
    labelled = {k for k, v in zip(table.column("key").to_pylist(), table.column("ec_lost").is_valid().to_pylist()) if v}
    assert undetected & labelled and not undetected & {k for k, v in zip(table.column("key").to_pylist(),
                                                                          table.column("ec").is_valid().to_pylist()) if v}
    assert verify_version(copy).ok
    assert train.main(["--labels", "ec_lost", "--data", str(copy), "--out", str(tmp_path / "runs"), "--name", "lost",
                       "--backbone", "mobilenet_v3_small", "--no-depth", "--input-size", "80", "64", "--batch-size", "8",
                       "--max-steps", "2", "--no-progress"]) == 0
    out = tmp_path / "eval"
    assert evaluate.main(["--checkpoint", str(tmp_path / "runs" / "lost" / "best.pt"), "--data", str(copy), "--start", "any",
                          "--policies", "stay,model", "--episodes", "2", "--steps", "2", "--workers", "1", "--out", str(out),
                          "--no-progress"]) == 0
