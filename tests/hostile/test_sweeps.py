"""Sweeps: a lock, nothing half-written, paths as values, specs that cannot make a version unreadable."""

from __future__ import annotations

import os
import shutil

import pytest

from pipelines.resolved import humans_dir, output_root
from tests.conftest import SMOKE
from tests.hostile.common import (
    assert_refused,
    command,
    run_command,
)


def test_a_second_sweep_into_the_same_version_meets_the_lock(smoke_run, tmp_path, capsys):
    import fcntl

    from pipelines.config import load_config
    from pipelines.dataset import resolve_inputs

    out = tmp_path / "out"
    config = load_config(SMOKE, [("output.root", str(out))])
    version = out / "smoke" / resolve_inputs(config).version_id
    version.mkdir(parents=True)
    fd = os.open(version, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # what a running sweep holds
    try:
        code, _, err = run_command("dataset", ["--config", str(SMOKE), "--out", str(out), "--no-progress"], capsys)
    finally:
        os.close(fd)
    assert_refused(code, err, "another sweep is writing this version")
    assert sorted(p.name for p in version.iterdir()) == []


def test_a_sweep_refused_before_its_first_scene_leaves_no_version_folder(smoke_run, tmp_path, monkeypatch, capsys):
    import pipelines.dataset
    from core.errors import UserError

    def refuse(*args, **kwargs):
        raise UserError("a worker refused its scene")

    monkeypatch.setattr(pipelines.dataset, "run_scenes", refuse)
    out = tmp_path / "out"
    code, _, err = run_command("dataset", ["--config", str(SMOKE), "--out", str(out), "--no-progress"], capsys)
    assert_refused(code, err, "a worker refused its scene")
    assert not list((out / "smoke").glob("v*")), sorted((out / "smoke").iterdir())


def test_paths_with_quotes_are_values_not_toml(tmp_path):
    """--out and --humans are passed as values: quotes cannot end the string and move the output."""
    from pipelines.config import load_config

    for name in ('x"y', "it's", 'a\\"b', "new\nline"):
        config = load_config(SMOKE, [("output.root", str(tmp_path / name)), ("assets.humans", str(tmp_path / name))])
        assert output_root(config) == tmp_path / name and humans_dir(config) == tmp_path / name


def test_a_spec_with_infinity_cannot_make_a_version_unreadable(smoke_labelled, tmp_path, capsys):
    """The issue's finding 2: `threshold = inf` used to be written into info.json as Infinity."""
    from core.files import json_text

    version = tmp_path / "version"
    shutil.copytree(smoke_labelled, version)
    spec = tmp_path / "ds_inf.toml"
    spec.write_text('name = "ds_inf"\nrule = "derivative"\nthreshold = inf\n')
    code, _, err = run_command("labels", ["--data", str(version), "--spec", str(spec), "--no-figures"], capsys)
    assert_refused(code, err, "threshold")
    assert command("labels").main(["--data", str(version), "--check"]) == 0
    with pytest.raises(ValueError):
        json_text({"threshold": float("inf")})
