"""Hostile input, reader by reader: every fault gives one error naming the file, exit != 0, nothing overwritten.

The matrix runs the commands users run (`make labels`, `make card`, `make verify`,
`training/train.py`, `make dataset`) on a private copy of the smoke version (or of a
config, spec, scenario pack or human pack) with one fault planted:

    truncated file | wrong schema or codebase_version | NaN | out-of-range value | duplicate key | missing file

and checks the exit code, the message (one `error:` line naming the file and the
problem; `verify` reports its problems as a list) and that no file already written
changed.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import shutil
import tarfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tests.conftest import SMOKE, relist

# ---------------------------------------------------------------- faults on files


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def rewrite_parquet(path: Path, change: Callable[[pa.Table], pa.Table]) -> None:
    """Rewrite with pyarrow directly (not through our validating writer), keeping the file metadata."""
    table = pq.read_table(path)
    pq.write_table(change(table).replace_schema_metadata(table.schema.metadata), path)


def set_cell(table: pa.Table, column: str, value, where: Callable[[dict], bool] = lambda row: True) -> pa.Table:
    rows = table.to_pylist()
    index = next(i for i, row in enumerate(rows) if where(row) and row[column] is not None)
    values = table.column(column).to_pylist()
    values[index] = value
    return table.set_column(table.schema.get_field_index(column), table.schema.field(column), pa.array(values, table.schema.field(column).type))


def duplicate_first_row(table: pa.Table) -> pa.Table:
    return pa.concat_tables([table, table.slice(0, 1)])


def drop_column(name: str) -> Callable[[pa.Table], pa.Table]:
    return lambda table: table.drop_columns([name])


def first_label_column(table: pa.Table) -> str:
    return next(n for n in table.column_names if n in ("ds", "ir", "ss", "ec"))


def rewrite_shard(path: Path, change: Callable[[list[tuple[str, bytes]]], list[tuple[str, bytes]]]) -> None:
    with tarfile.open(path) as tar:
        members = [(m.name, tar.extractfile(m).read()) for m in tar.getmembers() if m.isfile()]
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        for name, data in change(members):
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    path.write_bytes(buffer.getvalue())


def labelled_key(shard: Path) -> str:
    """A sample of this shard that training uses (it has an `ec` label)."""
    labels = pq.read_table(shard.parent.parent / "labels.parquet").to_pylist()
    with tarfile.open(shard) as tar:
        keys = {m.name.split(".")[0] for m in tar.getmembers()}
    return next(row["key"] for row in labels if row["ec"] is not None and row["key"] in keys)


def shard_without_depth(shard: Path) -> None:
    key = labelled_key(shard)
    rewrite_shard(shard, lambda members: [(n, d) for n, d in members if n != f"{key}.depth.png"])


def shard_with_broken_jpeg(shard: Path) -> None:
    key = labelled_key(shard)
    rewrite_shard(shard, lambda members: [(n, b"\xff\xd8 not a jpeg" if n == f"{key}.face.jpg" else d) for n, d in members])


def shard_with_duplicate_sample(shard: Path) -> None:
    key = labelled_key(shard)
    rewrite_shard(shard, lambda members: members + [(n, d) for n, d in members if n.split(".")[0] == key])


def bad_label(probabilities: list[float]) -> Callable[[pa.Table], pa.Table]:
    return lambda table: set_cell(table, "ec", {"h": probabilities, "v": [0.0, 1.0, 0.0]})


def edit_json(path: Path, change: Callable[[dict], None]) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data, indent=2))


def json_with_duplicate_key(path: Path) -> None:
    text = path.read_text()
    path.write_text(text.replace('{\n', '{\n  "seed": 12345,\n', 1))


def set_nan_seed(path: Path) -> None:
    text, count = re.subn(r'\n  "seed": \d+', '\n  "seed": NaN', path.read_text())
    assert count == 1
    path.write_text(text)


# ---------------------------------------------------------------- commands


def cmd_labels(version: Path, tmp: Path) -> list[str]:
    return ["labels", "--data", str(version), "--method", "all", "--no-figures"]


def cmd_card(version: Path, tmp: Path) -> list[str]:
    return ["card", "card", "--data", str(version), "--no-figures"]


def cmd_verify(version: Path, tmp: Path) -> list[str]:
    return ["card", "verify", "--data", str(version)]


def cmd_train(version: Path, tmp: Path) -> list[str]:
    return ["train", "--labels", "ec", "--data", str(version), "--max-steps", "1", "--batch-size", "4", "--out", str(tmp / "runs"), "--no-progress"]


def entry(name: str):
    if name == "labels":
        from labelers.cli import main
    elif name == "card":
        from datacards.cli import main
    elif name == "train":
        from training.train import main
    else:
        from pipelines.cli import main
    return main


def invoke(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = entry(argv[0])(argv[1:])
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


def assert_one_clear_error(code: int, out: str, err: str, names: str, problem: str) -> None:
    assert code not in (0, None), f"exit {code}; stdout {out!r}"
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), f"expected one error line, got {lines}"
    assert names in lines[0], f"{names!r} not named in {lines[0]!r}"
    assert re.search(problem, lines[0]), f"problem {problem!r} not in {lines[0]!r}"


# ---------------------------------------------------------------- the dataset-version matrix


@dataclass(frozen=True)
class Fault:
    reader: str
    fault: str
    file: str  # relative to the version folder
    plant: Callable[[Path], None]
    problem: str  # regex the message must match
    commands: tuple[str, ...]

    @property
    def relist(self) -> bool:
        """Content faults also update info.json's size and sha256 for the file, so that the
        content validators (not the cheap size check every command makes) must catch them."""
        return self.fault in ("schema", "nan", "range", "duplicate") and self.reader != "info"




SCORES = "scores/train-00000.parquet"
SHARD = "shards/train-000000.tar"
TABLE_COMMANDS = ("labels", "card", "verify")
LABEL_COMMANDS = ("labels", "card", "train", "verify")
INFO_COMMANDS = ("labels", "card", "train", "verify")

VERSION_FAULTS = [
    Fault("scores", "truncated", SCORES, truncate, "truncated", TABLE_COMMANDS),
    Fault("scores", "schema", SCORES, lambda p: rewrite_parquet(p, drop_column("score")), "missing columns.*score|schema", TABLE_COMMANDS),
    Fault("scores", "nan", SCORES, lambda p: rewrite_parquet(p, lambda t: set_cell(t, "score", float("nan"))), "NaN", TABLE_COMMANDS),
    Fault("scores", "range", SCORES, lambda p: rewrite_parquet(p, lambda t: set_cell(t, "occlusion", 1.5)), "occlusion.*allowed", TABLE_COMMANDS),
    Fault("scores", "duplicate", SCORES, lambda p: rewrite_parquet(p, duplicate_first_row), "duplicate keys", TABLE_COMMANDS),
    Fault("scores", "missing", SCORES, lambda p: p.unlink(), "missing", TABLE_COMMANDS),
    Fault("scenes", "truncated", "scenes.parquet", truncate, "truncated", ("card", "verify")),
    Fault("scenes", "schema", "scenes.parquet", lambda p: rewrite_parquet(p, drop_column("seed")), "missing columns.*seed|schema", ("card", "verify")),
    Fault("scenes", "nan", "scenes.parquet", lambda p: rewrite_parquet(p, lambda t: set_cell(t, "center_occlusion", float("nan"))), "NaN", ("card", "verify")),
    Fault("scenes", "range", "scenes.parquet", lambda p: rewrite_parquet(p, lambda t: set_cell(t, "identity", -4)), "identity.*allowed", ("card", "verify")),
    Fault("scenes", "duplicate", "scenes.parquet", lambda p: rewrite_parquet(p, duplicate_first_row), "duplicate keys", ("card", "verify")),
    Fault("scenes", "missing", "scenes.parquet", lambda p: p.unlink(), "missing", ("card", "verify")),
    Fault("labels", "truncated", "labels.parquet", truncate, "truncated|not a readable Parquet", LABEL_COMMANDS),
    Fault("labels", "schema", "labels.parquet", lambda p: rewrite_parquet(p, lambda t: t.drop_columns([first_label_column(t)])), "lacks|missing|schema", LABEL_COMMANDS),
    Fault("labels", "nan", "labels.parquet", lambda p: rewrite_parquet(p, bad_label([float("nan"), 0.5, 0.5])), "NaN", LABEL_COMMANDS),
    Fault("labels", "range", "labels.parquet", lambda p: rewrite_parquet(p, bad_label([1.5, -0.5, 0.0])), "not probability distributions", LABEL_COMMANDS),
    Fault("labels", "duplicate", "labels.parquet", lambda p: rewrite_parquet(p, duplicate_first_row), "duplicate keys", LABEL_COMMANDS),
    Fault("labels", "missing", "labels.parquet", lambda p: p.unlink(), "missing", LABEL_COMMANDS),
    Fault("shards", "truncated", SHARD, truncate, "truncated", ("train", "verify")),
    Fault("shards", "schema", SHARD, shard_without_depth, "lacks.*depth|depth.png", ("train", "verify")),
    Fault("shards", "range", SHARD, shard_with_broken_jpeg, "does not decode|face.jpg|sha256", ("train", "verify")),
    Fault("shards", "duplicate", SHARD, shard_with_duplicate_sample, "duplicate|twice|sha256", ("train", "verify")),
    Fault("shards", "missing", SHARD, lambda p: p.unlink(), "missing", ("train", "verify")),
    Fault("info", "truncated", "info.json", truncate, "not valid JSON", INFO_COMMANDS),
    Fault("info", "codebase", "info.json", lambda p: edit_json(p, lambda d: d.update(codebase_version="v0.1")), "codebase_version", INFO_COMMANDS),
    Fault("info", "nan", "info.json", set_nan_seed, "NaN", INFO_COMMANDS),
    Fault("info", "range", "info.json", lambda p: edit_json(p, lambda d: d["counts"].update(cells=-5)), "counts.*cells", INFO_COMMANDS),
    Fault("info", "duplicate", "info.json", json_with_duplicate_key, "duplicate key.*seed", INFO_COMMANDS),
    Fault("info", "missing", "info.json", lambda p: p.unlink(), "no info.json|not a finished", INFO_COMMANDS),
]

CASES = [pytest.param(f, c, id=f"{f.reader}-{f.fault}-{c}") for f in VERSION_FAULTS for c in f.commands]


@pytest.mark.parametrize("fault, command", CASES)
def test_a_damaged_version_file_is_named_and_nothing_is_overwritten(fault, command, smoke_labelled, tmp_path, capsys):
    version = tmp_path / smoke_labelled.name
    shutil.copytree(smoke_labelled, version)
    fault.plant(version / fault.file)
    if fault.relist:
        relist(version, fault.file)
    before = snapshot(version)
    code, out, err = invoke({"labels": cmd_labels, "card": cmd_card, "verify": cmd_verify, "train": cmd_train}[command](version, tmp_path), capsys)
    if command == "verify":  # a report: one line per problem, exit 1, a stamp recording the failure
        assert code == 1 and "FAILED" in out
        assert Path(fault.file).name in out, out
        before.pop(".verified.json", None)
        after = snapshot(version)
        after.pop(".verified.json", None)
        assert after == before
        return
    name = "info.json" if fault.reader == "info" else Path(fault.file).name
    assert_one_clear_error(code, out, err, name, fault.problem)
    assert snapshot(version) == before
    assert not list((tmp_path / "runs").rglob("*.pt"))  # a training run that met bad data saved no model


# ---------------------------------------------------------------- TOML inputs: configs, label specs, scenario packs

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class TomlFault:
    fault: str
    change: Callable[[str], str] | None  # None: the file is missing
    problem: str


def cut_mid_assignment(text: str) -> str:
    """Truncate just after the `=` of the last assignment: what a half-written file looks like."""
    last = [i for i, line in enumerate(text.splitlines()) if "=" in line and not line.lstrip().startswith("#")][-1]
    lines = text.splitlines()
    return "\n".join(lines[:last] + [lines[last].split("=")[0] + "="])


def replace_line(key: str, value: str) -> Callable[[str], str]:
    def change(text: str) -> str:
        lines = text.splitlines()
        index = next(i for i, line in enumerate(lines) if line.split("=")[0].strip() == key)
        lines[index] = f"{key} = {value}"
        return "\n".join(lines) + "\n"
    return change


def duplicate_line(key: str) -> Callable[[str], str]:
    def change(text: str) -> str:
        lines = text.splitlines()
        index = next(i for i, line in enumerate(lines) if line.split("=")[0].strip() == key)
        return "\n".join(lines[:index + 1] + [lines[index]] + lines[index + 1:]) + "\n"
    return change


def toml_faults(schema: tuple[str, str, str], nan: tuple[str, str, str], out_of_range: tuple[str, str, str], duplicate: str) -> list[TomlFault]:
    """The six faults of one TOML reader; the middle ones as (key, bad value, what the message must name)."""
    return [
        TomlFault("truncated", cut_mid_assignment, "not valid TOML|Invalid"),
        *(TomlFault(name, replace_line(key, value), needle) for name, (key, value, needle) in
          (("schema", schema), ("nan", nan), ("range", out_of_range))),
        TomlFault("duplicate", duplicate_line(duplicate), "not valid TOML|overwrite|duplicate"),
        TomlFault("missing", None, "missing|not found|no such"),
    ]


TOML_FILES = {  # reader: (valid base file, faults)
    "config": (SMOKE, toml_faults(("cols", '"eight"', "grid.cols"), ("spacing", "nan", "grid.spacing"), ("rows", "-3", "grid.rows"), "seed")),
    "label-spec": (REPO / "labelers/specs/ec.toml", toml_faults(("window", '"five"', "window"), ("sigma", "nan", "sigma"),
                                                              ("border", "-1", "border"), "window")),
    "scenario-pack": (REPO / "configs/scenarios/indoor.toml", toml_faults(("occluders", '"one"', "occluders"),
                                                                        ("occlusion_range", "[nan, 0.7]", "occlusion_range"),
                                                                        ("occlusion_range", "[0.1, 1.5]", "occlusion_range"), "source")),
}

TOML_CASES = [pytest.param(reader, f, id=f"{reader}-{f.fault}") for reader, (_, faults) in TOML_FILES.items() for f in faults]


@pytest.mark.parametrize("reader, fault", TOML_CASES)
def test_a_damaged_toml_input_is_named_and_nothing_is_written(reader, fault, smoke_labelled, tmp_path, capsys):
    base, _ = TOML_FILES[reader]
    bad = tmp_path / f"bad-{reader}.toml"
    if fault.change is not None:
        bad.write_text(fault.change(base.read_text()))
    out = tmp_path / "out"
    if reader == "label-spec":
        version = tmp_path / smoke_labelled.name
        shutil.copytree(smoke_labelled, version)
        before = snapshot(version)
        code, stdout, err = invoke(["labels", "--data", str(version), "--spec", str(bad), "--no-figures"], capsys)
        assert snapshot(version) == before
    else:
        argv = ["dataset", "--config", str(bad), "--out", str(out), "--no-progress"] if reader == "config" else \
            ["dataset", "--config", str(SMOKE), "--set", f'scene.scenario="{bad}"', "--out", str(out), "--no-progress"]
        code, stdout, err = invoke(argv, capsys)
        assert not out.exists() or not any(out.rglob("*")), sorted(out.rglob("*"))
    assert_one_clear_error(code, stdout, err, bad.name, fault.problem)


# ---------------------------------------------------------------- the human pack

BODY = "0_body_skin.npz"  # the body part of the converted pack (tests/conftest.py)


def pack_copy(tmp_path: Path, source: Path) -> Path:
    """A pack whose human_01 files can be changed: links to the converted pack elsewhere."""
    pack = tmp_path / "humans"
    pack.mkdir()
    for entry in source.iterdir():
        if entry.name == "human_01":
            (pack / entry.name).mkdir()
            for file in entry.iterdir():
                (pack / entry.name / file.name).symlink_to(file.resolve())
        else:
            (pack / entry.name).symlink_to(entry.resolve())
    return pack


def replace_file(path: Path, data: bytes) -> None:
    path.unlink()
    path.write_bytes(data)


def edit_mesh(change: Callable[[dict], None]) -> Callable[[Path], None]:
    def plant(pack: Path) -> None:
        path = pack / "human_01" / BODY
        arrays = dict(np.load(path))
        change(arrays)
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        replace_file(path, buffer.getvalue())
    return plant


def set_first(name: str, value) -> Callable[[dict], None]:
    def change(arrays: dict) -> None:
        arrays[name] = arrays[name].copy()
        arrays[name].flat[0] = value if not callable(value) else value(arrays)
    return change


def meta_without_shapes(pack: Path) -> None:
    path = pack / "human_01" / "meta.json"
    meta = json.loads(path.read_text())
    del meta["shapes"]
    replace_file(path, json.dumps(meta).encode())


HUMAN_FAULTS = [
    pytest.param("truncated", lambda p: replace_file(p / "human_01" / BODY, (p / "human_01" / BODY).read_bytes()[:5000]), BODY,
                 "unreadable mesh part", id="truncated-mesh"),
    pytest.param("schema", meta_without_shapes, "meta.json", "incomplete character metadata, lacks key .shapes", id="schema-meta"),
    pytest.param("schema", edit_mesh(lambda a: a.pop("uv")), BODY, "uv", id="schema-mesh"),
    pytest.param("nan", edit_mesh(set_first("vert", float("nan"))), BODY, "NaN|not finite", id="nan-vertex"),
    pytest.param("range", edit_mesh(set_first("face", lambda a: len(a["vert"]) + 10)), BODY, "face index|out of range", id="range-face-index"),
    pytest.param("duplicate", lambda p: (p / "human_1").symlink_to((p / "human_02").resolve()), "human_1", "human 1.*twice|both", id="duplicate-id"),
    pytest.param("missing", lambda p: (p / "human_01" / BODY).unlink(), BODY, "unreadable mesh part|missing", id="missing-mesh"),
]


@pytest.mark.parametrize("fault, plant, named, problem", HUMAN_FAULTS)
def test_a_damaged_human_pack_is_named_and_nothing_is_written(fault, plant, named, problem, smoke_run, tmp_path, capsys,
                                                             converted_pack):
    pack = pack_copy(tmp_path, converted_pack)
    plant(pack)
    out = tmp_path / "out"
    code, stdout, err = invoke(["dataset", "--config", str(SMOKE), "--set", f'assets.humans="{pack}"', "--out", str(out), "--no-progress"], capsys)
    assert_one_clear_error(code, stdout, err, named, problem)
    assert not out.exists() or not any(out.rglob("*")), sorted(out.rglob("*"))
