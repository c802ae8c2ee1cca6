"""Damaged files inside a version: one error line per command, nothing written."""

from __future__ import annotations

import io
import shutil
import tarfile
from pathlib import Path

import pytest

from tests.conftest import relist
from tests.hostile.common import (
    assert_refused,
    command,
    run_command,
    snapshot,
)


def edit_info(version: Path, data: bytes) -> None:
    (version / "info.json").write_bytes(data)


def shard_member(version: Path, suffix: str, data: bytes | None) -> None:
    """Replace (or with None drop) one member of the first train shard's first sample, and relist the shard."""
    shard = version / "shards" / "train-000000.tar"
    with tarfile.open(shard) as tar:
        members = [(m.name, tar.extractfile(m).read()) for m in tar.getmembers() if m.isfile()]
    key = members[0][0].split(".")[0]
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        for name, payload in members:
            if name == f"{key}.{suffix}":
                if data is None:
                    continue
                payload = data
            info = tarfile.TarInfo(name)
            info.size = len(payload)
            tar.addfile(info, io.BytesIO(payload))
    shard.write_bytes(buffer.getvalue())
    relist(version, "shards/train-000000.tar")


def flip_last_byte(path: Path) -> None:
    """The same size, other bytes (a tar's last padding byte: every reader still reads it): only a checksum sees it."""
    data = bytearray(path.read_bytes())
    data[-1] ^= 0xFF
    path.write_bytes(bytes(data))


PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000") + b"\x00" * 16 + b"IEND\xaeB`\x82"
VERSION_CASES = [
    pytest.param("labels", lambda v: edit_info(v, b"\x00\x00binary"), ["--method", "all", "--no-figures"], "binary file", id="labels-info-binary"),
    pytest.param("card", lambda v: edit_info(v, b"\x00\x00binary"), ["--no-figures"], "binary file", id="card-info-binary"),
    pytest.param("train", lambda v: edit_info(v, b"\x00\x00binary"), [], "binary file", id="train-info-binary"),
    pytest.param("replay", lambda v: edit_info(v, b"\x00\x00binary"), [], "binary file", id="replay-info-binary"),
    pytest.param("eval", lambda v: edit_info(v, b"\x00\x00binary"), [], "binary file", id="eval-info-binary"),
    pytest.param("labels", lambda v: edit_info(v, "{\"name\": \"caf\xe9\"}".encode("latin-1")), ["--method", "all", "--no-figures"],
                 "not UTF-8", id="labels-info-latin1"),
    pytest.param("card", lambda v: edit_info(v, "{\"name\": \"caf\xe9\"}".encode("latin-1")), ["--no-figures"], "not UTF-8", id="card-info-latin1"),
    pytest.param("train", lambda v: edit_info(v, "{\"name\": \"caf\xe9\"}".encode("latin-1")), [], "not UTF-8", id="train-info-latin1"),
    pytest.param("replay", lambda v: edit_info(v, "{\"name\": \"caf\xe9\"}".encode("latin-1")), [], "not UTF-8", id="replay-info-latin1"),
    pytest.param("eval", lambda v: edit_info(v, "{\"name\": \"caf\xe9\"}".encode("latin-1")), [], "not UTF-8", id="eval-info-latin1"),
    pytest.param("labels", lambda v: flip_last_byte(v / "shards" / "train-000000.tar"), ["--method", "all", "--no-figures"],
                 "sha256 is not the one info.json records", id="labels-checksum"),
    pytest.param("card", lambda v: flip_last_byte(v / "shards" / "train-000000.tar"), ["--no-figures"],
                 "sha256 is not the one info.json records", id="card-checksum"),
    pytest.param("card", lambda v: shard_member(v, "face.jpg", PNG), ["--no-figures"], "face.jpg is not a whole JPEG", id="card-face-not-jpeg"),
    pytest.param("card", lambda v: shard_member(v, "json", b"\xff\xfe{"), ["--no-figures"], "json is unreadable", id="card-json-not-utf8"),
    pytest.param("card", lambda v: shard_member(v, "json", b"{\"score\": NaN}"), ["--no-figures"], "json is unreadable", id="card-json-nan"),
    pytest.param("card", lambda v: shard_member(v, "depth.png", None), ["--no-figures"], "lacks depth.png", id="card-depth-missing"),
    pytest.param("card", lambda v: shard_member(v, "depth.png", b"\xff\xd8 a jpeg?\xff\xd9"), ["--no-figures"], "depth.png is not a whole PNG",
                 id="card-depth-not-png"),
]


def version_argv(name: str, version: Path, out: Path, extra: list[str]) -> list[str]:
    return {"labels": ["--data", str(version), *extra], "card": ["card", "--data", str(version), *extra],
            "train": ["--labels", "ec", "--data", str(version), "--out", str(out), "--no-progress", *extra],
            "replay": ["--data", str(version), "--out", str(out / "replay"), "--no-progress", *extra],
            "eval": ["--data", str(version), "--policies", "stay", "--episodes", "1", "--out", str(out / "eval"), "--no-progress", *extra]}[name]


@pytest.mark.parametrize("name, plant, extra, needle", VERSION_CASES)
def test_a_damaged_file_inside_a_version_gives_one_line(name, plant, extra, needle, smoke_labelled, tmp_path, capsys):
    version = tmp_path / "version"
    shutil.copytree(smoke_labelled, version)
    plant(version)
    before = snapshot(version)
    out = tmp_path / "out"
    code, _, err = run_command(name, version_argv(name, version, out, extra), capsys)
    assert_refused(code, err, needle)
    assert snapshot(version) == before
    assert not out.exists()


@pytest.mark.parametrize("name, workers", [("train", 0), ("train", 1), ("replay", 0)],
                         ids=["train-in-process", "train-in-a-dataloader-worker", "replay"])
def test_a_bad_depth_png_stops_training_or_replay_with_one_line_and_no_output(name, workers, smoke_labelled, tmp_path, capfd):
    """capfd, not capsys: OpenCV's own warnings go to the process's stderr, past sys.stderr."""
    import pyarrow.parquet as pq

    version = tmp_path / "version"
    shutil.copytree(smoke_labelled, version)
    labelled = {r["key"] for r in pq.read_table(version / "labels.parquet").to_pylist() if r["ec"] is not None}
    shard = version / "shards" / "train-000000.tar"
    with tarfile.open(shard) as tar:
        members = [(m.name, tar.extractfile(m).read()) for m in tar.getmembers() if m.isfile()]
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        for member, payload in members:
            if member.endswith(".depth.png") and member.split(".")[0] in labelled:
                payload = b"\x89PNG\r\n\x1a\n garbage IEND\xaeB`\x82"  # the right signature, nothing decodable inside
            info = tarfile.TarInfo(member)
            info.size = len(payload)
            tar.addfile(info, io.BytesIO(payload))
    shard.write_bytes(buffer.getvalue())
    relist(version, "shards/train-000000.tar")
    runs = tmp_path / "runs"
    argv = (["--labels", "ec", "--data", str(version), "--out", str(runs), "--name", "bad", "--max-steps", "2", "--batch-size", "4",
             "--workers", str(workers), "--select", "loss", "--no-progress"] if name == "train" else
            ["--data", str(version), "--split", "train", "--policies", "stay,parallax", "--out", str(runs / "bad"), "--no-progress"])
    capfd.readouterr()
    code = command(name).main(argv)
    err = capfd.readouterr().err
    assert_refused(code, err, r"train-000000\.tar: sample .* does not decode|depth\.png is not a valid 16-bit PNG")
    assert "Traceback" not in err and not (runs / "bad").exists()
