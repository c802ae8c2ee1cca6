"""Crash safety: SIGKILL a sweep (and `make labels`) at chosen and random moments, rerun, compare.

Kills at named failpoints (a scene write, a shard write, after the tables, after info.json,
inside a table write) and at random moments of a 2-worker run (the whole process group).
After every kill no file under a final name is partial; the rerun ends with the same files,
byte for byte, as an uninterrupted sweep.
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

from core.files import sha256_file
from schemas.failpoints import ENV
from schemas.info import open_version
from schemas.samples import read_samples
from tests.conftest import REPO, SMOKE

pytestmark = pytest.mark.slow


def sweep(out, workers=1, failpoint=None, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop(ENV, None)
    if failpoint:
        env[ENV] = failpoint
    cmd = [sys.executable, "-m", "pipelines.cli", "--config", str(SMOKE), "--out", str(out), "--workers", str(workers), "--no-progress"]
    return subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **kwargs)


def assert_no_partial_final_files(version_dir):
    for path in version_dir.rglob("*"):
        if path.is_file() and not path.name.startswith(".") and ".work" not in path.parts:
            if path.suffix == ".parquet":
                pq.read_table(path)  # raises on a truncated file
            elif path.suffix == ".tar":
                read_samples(path)


def test_killed_sweeps_resume_to_the_uninterrupted_version(smoke_run, tmp_path):
    _, reference = smoke_run
    version_dir = tmp_path / "smoke" / reference.name
    for failpoint in ("scene_write:2", "table_write:3", "shard_write:40", "finalize:1", "info_written:1"):
        process = sweep(tmp_path, failpoint=failpoint)
        process.wait(timeout=600)
        assert process.returncode == -signal.SIGKILL, (failpoint, process.stderr.read().decode()[-2000:])
        assert_no_partial_final_files(version_dir)
    rng = np.random.default_rng(0)
    for _ in range(2):  # random moments of a 2-worker run: kill the driver and its workers together
        process = sweep(tmp_path, workers=2, start_new_session=True)
        time.sleep(float(rng.uniform(3.0, 12.0)))
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=60)
        assert_no_partial_final_files(version_dir)
    final = sweep(tmp_path)
    final.wait(timeout=600)
    assert final.returncode == 0, final.stderr.read().decode()[-2000:]
    resumed = open_version(version_dir)
    for entry in open_version(reference).info.files:
        assert sha256_file(resumed.path / entry.path) == entry.sha256, entry.path
    scene_ids = pq.read_table(resumed.path / "scenes.parquet").column("scene_id").to_pylist()
    assert scene_ids == sorted(set(scene_ids)) == [0, 1, 2]
    assert not list(resumed.path.rglob(".*tmp-*")) and not (resumed.path / ".work").exists()


def labels(version_dir, failpoint=None):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop(ENV, None)
    if failpoint:
        env[ENV] = failpoint
    cmd = [sys.executable, "-m", "labelers.cli", "--data", str(version_dir), "--method", "all", "--no-figures"]
    return subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, timeout=300)


def test_killed_labels_leave_the_old_table_or_the_new_one(smoke_labelled, tmp_path):
    import shutil

    copy = tmp_path / smoke_labelled.name
    shutil.copytree(smoke_labelled, copy)
    before = (copy / "labels.parquet").read_bytes()
    assert labels(copy, "table_write:1").returncode == -signal.SIGKILL  # dies before the rename
    assert (copy / "labels.parquet").read_bytes() == before
    assert labels(copy, "labels_write:1").returncode == -signal.SIGKILL  # renamed, info.json not updated
    assert labels(copy).returncode == 0
    assert (copy / "labels.parquet").read_bytes() == before  # same specs, same scores: same bytes
    info = open_version(copy).info
    entry = next(f for f in info.files if f.path == "labels.parquet")
    assert entry.sha256 == sha256_file(copy / "labels.parquet")


def test_a_worker_killed_mid_scene_stops_the_sweep_with_an_error_and_the_rerun_finishes(smoke_run, tmp_path):
    """A worker dying (here: SIGKILL in the worker's scene write) must not hang the driver."""
    _, reference = smoke_run
    process = sweep(tmp_path, workers=2, failpoint="scene_write:1")
    process.wait(timeout=600)
    err = process.stderr.read().decode()
    assert process.returncode == 2, err[-2000:]
    assert "worker process died" in err and "rerun the same command" in err
    final = sweep(tmp_path, workers=2)
    final.wait(timeout=600)
    assert final.returncode == 0, final.stderr.read().decode()[-2000:]
    resumed = open_version(tmp_path / "smoke" / reference.name)
    for entry in open_version(reference).info.files:
        assert sha256_file(resumed.path / entry.path) == entry.sha256, entry.path
