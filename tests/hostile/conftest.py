"""The hostile tests' fixtures, built once for the package: the workspace and a read-only file system."""

from __future__ import annotations

import os
import re
import shutil
import zipfile
from pathlib import Path

import pytest

from tests.conftest import REPO
from tests.hostile.common import Payload, ShellPayload, plant_evaluations


@pytest.fixture(scope="package")
def workspace(smoke_labelled, tmp_path_factory) -> Path:
    """version/ (labelled smoke copy), runs/tiny/best.pt (a real checkpoint) and hostile files in files/."""
    import torch

    from training.train import main as train

    root = tmp_path_factory.mktemp("hostile")
    version = root / "version"
    shutil.copytree(smoke_labelled, version)
    assert train(["--labels", "ec", "--data", str(version), "--backbone", "mobilenet_v3_small", "--input-size", "64", "64",
                  "--max-steps", "1", "--batch-size", "4", "--select", "loss", "--out", str(root / "runs"), "--name", "tiny",
                  "--no-progress"]) == 0
    files = root / "files"
    files.mkdir()
    good = root / "runs" / "tiny" / "best.pt"
    state = torch.load(good, weights_only=True)
    torch.save({**state, "extra": Payload(root / "PWNED")}, files / "evil.pt")
    torch.save({**state, "extra": ShellPayload(root / "PWNED")}, files / "evil-os.pt")  # torch: "unsupported GLOBAL posix"
    torch.save(state["model"], files / "foreign.pt")  # a bare state dict, not a train.py checkpoint
    torch.save({**state, "model_args": {"backbone": "resnet18", "depth": False}}, files / "mismatch.pt")
    (files / "text.pt").write_text("this is not a checkpoint\n")
    (files / "empty.pt").write_bytes(b"")
    (files / "garbage.pt").write_bytes(os.urandom(4096))
    (files / "truncated.pt").write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with zipfile.ZipFile(files / "zip.pt", "w") as z:
        z.writestr("archive/data.pkl", b"\x80\x04not a pickle")
    (files / "folder.pt").mkdir()
    (files / "binary.toml").write_bytes(b"\x00\x01\x02binary\xff\xfe")
    (files / "latin1.toml").write_bytes("[dataset]\nname = \"caf\xe9\"\n".encode("latin-1"))
    (files / "nested.toml").write_text("x = " + "[" * 3000 + "]" * 3000 + "\n")
    (files / "a-file").write_text("a regular file where a folder should be\n")
    plant_evaluations(files)
    (files / "binary-checkout").mkdir()
    (files / "binary-checkout" / "human_01_standing.proto").write_bytes(b"\x00\x01 not a PROTO \xff")
    for key, value in (("threshold", "inf"), ("threshold", "nan"), ("threshold", "-1")):
        (files / f"ds-{key}-{value}.toml").write_text(f'name = "ds_x"\nrule = "derivative"\n{key} = {value}\n')
    ec = (REPO / "labelers/specs/ec.toml").read_text()
    for key, value in (("sigma", "inf"), ("sigma", "nan"), ("sigma", "0"), ("none_threshold", "nan"), ("none_threshold", "inf"),
                       ("window", "0"), ("smoothing", "2"), ("border", "4"), ("border", "-1")):
        text = re.sub(rf"^{key} = .*$", f"{key} = {value}", ec, flags=re.M) if re.search(rf"^{key} =", ec, flags=re.M) else ec + f"\n{key} = {value}\n"
        (files / f"ec-{key}-{value}.toml").write_text(text.replace('name = "ec"', 'name = "ec_x"'))
    return root


@pytest.fixture(scope="package")
def read_only(smoke_labelled, tmp_path_factory):
    """A read-only file system holding a copy of the labelled smoke version (version/) and an empty folder (out/)."""
    import subprocess

    mount = tmp_path_factory.mktemp("read-only")
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(mount)], check=True)
    shutil.copytree(smoke_labelled, mount / "version")
    (mount / "out").mkdir()
    subprocess.run(["mount", "-o", "remount,ro", str(mount)], check=True)
    yield mount
    subprocess.run(["umount", "-l", str(mount)], check=True)
