"""Read-only folders (a tmpfs remounted read-only, as root in CI) and files a version does not list."""

from __future__ import annotations

import dataclasses
import os
import shutil

import pytest

from tests.conftest import SMOKE
from tests.hostile.common import (
    T,
    V,
    assert_refused,
    fill,
    run_command,
    snapshot,
)

RO, RV = "{ro}/out", "{ro}/version"
READ_ONLY = [
    pytest.param("labels", ["--data", RV, "--method", "all", "--no-figures"], id="labels-version"),
    pytest.param("card", ["card", "--data", RV, "--no-figures"], id="card-version"),
    pytest.param("dataset", ["--config", str(SMOKE), "--out", RO, "--no-progress"], id="dataset-out"),
    pytest.param("train", ["--labels", "ec", "--data", V, "--out", RO, "--no-progress"], id="train-out"),
    pytest.param("replay", ["--data", V, "--out", f"{RO}/replay", "--no-progress"], id="replay-out"),
    pytest.param("eval", ["--data", V, "--policies", "stay", "--out", f"{RO}/eval", "--no-progress"], id="eval-out"),
    pytest.param("card", ["publish", "--data", V, "--dist", RO], id="publish-dist"),
    pytest.param("experiments", ["--data", V, "--episodes", "0", "--out", f"{RO}/exp"], id="experiments-out"),
    pytest.param("policy", ["--config", str(SMOKE), "--out", f"{T}/data", "--runs", f"{RO}/runs"], id="policy-runs"),
    pytest.param("assets", ["--out", f"{RO}/pool"], id="assets-out"),
]


@pytest.mark.parametrize("name, argv", READ_ONLY)
def test_a_read_only_folder_is_refused_before_any_work(name, argv, read_only, workspace, tmp_path, capsys):
    filled = [a.replace("{ro}", str(read_only)) for a in fill(tuple(argv), workspace, tmp_path / "out")]
    before = snapshot(workspace)
    code, _, err = run_command(name, filled, capsys)
    assert_refused(code, err, "Read-only file system")
    assert snapshot(workspace) == before and not (tmp_path / "out").exists()


def test_verify_verifies_a_read_only_version(read_only, capsys):
    """A downloaded or mounted read-only copy: verified, exit 0; the stamp is skipped and the output says so."""
    code, out, err = run_command("card", ["verify", "--data", str(read_only / "version")], capsys)
    assert code == 0, err
    assert out.splitlines()[-1].startswith("verified: ") and "no .verified.json written (Read-only file system)" in out
    assert not (read_only / "version" / ".verified.json").exists()


def test_an_unreachable_registry_leaves_no_empty_folder(tmp_path, monkeypatch, capsys):
    """activeface-assets where no index answers: one line, and neither the pool folder nor wheels/ stays behind."""
    empty = tmp_path / "no-wheels"
    empty.mkdir()
    for key, value in (("PIP_NO_INDEX", "1"), ("PIP_FIND_LINKS", str(empty)), ("PIP_CONFIG_FILE", os.devnull)):
        monkeypatch.setenv(key, value)
    out = tmp_path / "out"
    code, _, err = run_command("assets", ["--out", str(out / "pool"), "--quiet"], capsys)
    assert_refused(code, err, r"could not download pybullet==")
    assert not out.exists()


def test_verify_reports_any_file_a_version_does_not_list(smoke_labelled, tmp_path, capsys):
    """A file some older build wrote into a version (e.g. replay/summary.json) fails `make verify`."""
    from datacards.cli import main

    version = tmp_path / "version"
    shutil.copytree(smoke_labelled, version)
    assert main(["verify", "--data", str(version)]) == 0
    (version / "replay").mkdir()
    (version / "replay" / "summary.json").write_text("{}\n")
    capsys.readouterr()
    assert main(["verify", "--data", str(version)]) == 1
    assert "replay/summary.json: not listed in info.json" in capsys.readouterr().out


def test_a_version_without_train_scenes_is_flagged_loudly_in_its_card(smoke_labelled):
    from datacards.card import no_train_warning
    from schemas.info import open_version

    info = open_version(smoke_labelled).info
    assert no_train_warning(info) == ""
    info.counts = dataclasses.replace(info.counts, scenes_by_split={"val": 1})  # what splits.train_scenes = 0 sweeps
    assert "WARNING: this version has no train scenes" in no_train_warning(info)
