"""A clone with no ../shared folder at all: the smoke sweep runs on generated humans; a pack config says what is missing."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pipelines.config import load_config
from pipelines.resolved import objects_dir
from tests.conftest import REPO


@pytest.fixture(scope="module")
def lone_clone(tmp_path_factory):
    """The working tree (tracked and new files) copied where its parent holds no `shared` folder."""
    root = tmp_path_factory.mktemp("elsewhere") / "activeface"
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                            capture_output=True, text=True, check=True).stdout.split()
    for name in listed:
        if (REPO / name).is_file():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, root / name)
    assert not (root.parent / "shared").exists()
    env = {k: v for k, v in os.environ.items() if k != "ACTIVEFACE_HUMANS"}
    env.update(PYTHONPATH=str(root))
    if "ACTIVEFACE_CACHE" not in env:  # the occluder pool as built here; the humans come from the machine's cache
        (root / ".cache").mkdir()
        (root / ".cache" / "objects").symlink_to(objects_dir(load_config(None)))
    return root, env


@pytest.mark.slow
def test_the_smoke_sweep_needs_nothing_outside_the_repository(lone_clone, tmp_path):
    root, env = lone_clone
    run = subprocess.run([sys.executable, "-m", "pipelines.cli", "--config", "configs/smoke.toml", "--out", str(tmp_path),
                          "--no-progress"], cwd=root, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    version = Path(run.stdout.strip().splitlines()[-1])
    assert version.parent.parent == tmp_path and (version / "info.json").is_file()
    import json

    humans = json.loads((version / "info.json").read_text())["assets"]["humans"]
    used = Path(humans["path"])  # a folder merely named *shared* (/tmp/noshared/...) is fine; ../shared is not
    assert humans["source"] == "anny" and humans["publishable"]
    assert not any(used.is_relative_to(folder.parent / "shared") for folder in (root, Path(__file__).resolve().parent.parent))


def test_a_pack_config_names_the_missing_pack(lone_clone, tmp_path):
    root, env = lone_clone
    run = subprocess.run([sys.executable, "-m", "pipelines.cli", "--config", "configs/thesis.toml", "--out", str(tmp_path),
                          "--no-progress"], cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 2 and run.stderr.count("error:") == 1
    assert "human pack not found" in run.stderr and "ACTIVEFACE_HUMANS" in run.stderr
    assert not any(tmp_path.iterdir())
