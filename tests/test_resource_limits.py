"""A full disk or a read-only output folder gives one clear message, exit 2, nothing damaged.

Uses a tiny tmpfs (mounted as root, as CI runs)."""

import subprocess

import pytest

from pipelines.cli import main
from tests.conftest import SMOKE

pytestmark = pytest.mark.slow


@pytest.fixture
def tiny_disk(tmp_path):
    mount = tmp_path / "disk"
    mount.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)], check=True)
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=True)


def test_full_disk_is_reported_by_name(tiny_disk, capsys):
    assert main(["--config", str(SMOKE), "--out", str(tiny_disk), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and "rerun the same command" in err and len(err.strip().splitlines()) == 1


def test_read_only_output_is_reported_by_name(tiny_disk, capsys):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_disk)], check=True)
    assert main(["--config", str(SMOKE), "--out", str(tiny_disk / "data"), "--workers", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Read-only file system" in err and str(tiny_disk) in err
