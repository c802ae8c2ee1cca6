"""The hostile-input matrix: every command (and the Gymnasium env) against every class of bad input.

Each case runs one command in this process on a workspace holding a labelled copy of the
smoke version, a real checkpoint trained on it and hostile files beside them, and asserts:
exit status 2 (130 for Ctrl-C), exactly one `error:` (or `interrupted:`) line on stderr that
names the problem, and not one byte changed anywhere in the workspace (output folders a
refused command was pointed at are never created).

Classes: argparse mistakes | Ctrl-C | non-finite or out-of-range numbers (TOML, specs, --set,
flags) | paths that lead outside their folder or into a dataset version | binary, non-UTF-8
and deeply nested text files | unwritable outputs | foreign, garbage, text and unsafe
checkpoints | label specs that do not fit the grid | damaged shard members.
The checkpoint payload tests below plant a `__reduce__` that would write a file.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shutil
import tarfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import SMOKE, relist

REPO = Path(__file__).resolve().parent.parent
COMMANDS = {
    "assets": "pipelines.make_assets", "dataset": "pipelines.cli", "labels": "labelers.cli", "card": "datacards.cli",
    "train": "training.train", "eval": "training.evaluate", "replay": "training.replay", "policy": "training.recipe",
    "experiments": "training.experiments", "compare": "training.compare", "checkpoint": "training.net.checkpoint",
    "humans": "pipelines.humans_cli",
}


def command(name: str):
    return __import__(COMMANDS[name], fromlist=["main"])


class Payload:
    """Unpickling this writes `marker`: what a hostile checkpoint would do."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "payload ran"))


class ShellPayload(Payload):
    """The same through os.system, a global torch words in lower case."""

    def __reduce__(self):
        return (os.system, (f"echo payload ran > {self.marker}",))


def plant_evaluations(files: Path) -> None:
    """files/cmp-<kind>/: evaluation folders whose summary.json or episodes.parquet is damaged."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    for kind, summary, episodes in (("summary-binary", b"\x00\x01binary\xff", b"x"), ("summary-text", b"not json at all", b"x"),
                                    ("summary-list", b"[1, 2]", b"x"), ("episodes-garbage", b"{}", os.urandom(2048)),
                                    ("episodes-empty", b"{}", b""), ("episodes-foreign", b"{}", None)):
        folder = files / f"cmp-{kind}"
        folder.mkdir()
        (folder / "summary.json").write_bytes(summary)
        if episodes is None:
            pq.write_table(pa.table({"a": [1, 2]}), folder / "episodes.parquet")
        else:
            (folder / "episodes.parquet").write_bytes(episodes)


# ---------------------------------------------------------------- the workspace


@pytest.fixture(scope="module")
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


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every path under `folder` with its size and modification time (ns): a write, even of the same bytes, changes it."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns, p.is_dir()) for p in sorted(folder.rglob("*"))}


def run_command(name: str, argv: list[str], capsys) -> tuple[int, str, str]:
    capsys.readouterr()
    code = command(name).main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code: int, err: str, needle: str, status: int = 2, head: str = "error: ") -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == status, f"exit {code}, stderr {err!r}"
    assert len(lines) == 1 and lines[0].startswith(head), f"expected one {head!r} line, got {lines}"
    assert re.search(needle, lines[0], flags=re.I), f"{needle!r} not in {lines[0]!r}"
    return lines[0]


# ---------------------------------------------------------------- the matrix

V, CK, F, T = "{version}", "{checkpoint}", "{files}", "{out}"  # placeholders filled per workspace


@dataclass(frozen=True)
class Case:
    name: str
    argv: tuple[str, ...]
    needle: str  # regex the one error line must match


def cases(command_name: str, *rows: tuple[str, list[str], str]) -> list:
    return [pytest.param(command_name, Case(name, tuple(argv), needle), id=f"{command_name}-{name}") for name, argv, needle in rows]


DATA_ARGS = ["--data", V]
SWEEP = ["--config", str(SMOKE), "--out", T, "--no-progress"]
TRAIN = ["--labels", "ec", "--data", V, "--out", T, "--max-steps", "1", "--no-progress"]
EVAL = ["--data", V, "--policies", "stay", "--episodes", "1", "--out", f"{T}/eval", "--no-progress"]
REPLAY = ["--data", V, "--out", f"{T}/replay", "--no-progress"]
EXPERIMENTS = ["--data", V, "--episodes", "0", "--max-steps", "1", "--out", f"{T}/exp"]
POLICY = ["--config", str(SMOKE), "--out", f"{T}/data", "--runs", f"{T}/runs"]
BAD_CHECKPOINTS = [("unsafe", "evil.pt", "refused.*could run code.*activeface-checkpoint convert"),
                   ("unsafe-os", "evil-os.pt", "refused.*could run code.*activeface-checkpoint convert"),
                   ("foreign", "foreign.pt", "not a checkpoint of activeface-train"),
                   ("mismatched-weights", "mismatch.pt", "do not fit"),
                   ("text", "text.pt", "not a checkpoint of activeface-train"),
                   ("empty", "empty.pt", "not a checkpoint of activeface-train"),
                   ("garbage", "garbage.pt", "not a checkpoint of activeface-train"),
                   ("truncated", "truncated.pt", "not a checkpoint|unreadable checkpoint"),
                   ("damaged-zip", "zip.pt", "unreadable checkpoint|not a checkpoint"),
                   ("folder", "folder.pt", "no checkpoint there")]

MATRIX = [
    # argparse: one line, exit 2, for every command
    *cases("assets", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("bad-int", ["--seed", "x"], "invalid int"),
           ("negative-seed", ["--seed", "-1", "--out", T], "--seed"), ("out-in-version", ["--out", f"{V}/pool"], "inside the dataset version"),
           ("out-under-file", ["--out", f"{F}/a-file/pool"], "is a file, not a folder")),
    *cases("dataset", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("bad-int", ["--workers", "x"], "invalid int"),
           ("bad-choice", ["--engine", "slurm"], "invalid choice"),
           *[(f"set-{k}-{v}", [*SWEEP, "--set", f"{k}={v}"], re.escape(k)) for k, v in (
               ("grid.spacing", "inf"), ("grid.spacing", "nan"), ("grid.spacing", "-inf"), ("grid.spacing", "2.0"), ("grid.distance", "inf"),
               ("camera.fovy", "0"), ("camera.fovy", "nan"), ("camera.near", "inf"), ("camera.far", "inf"), ("dataset.seed", "-1"),
               ("dataset.seed", "99999999999"), ("face.crop_margin", "nan"), ("scene.scale_jitter", "inf"), ("gallery.elevation", "nan"),
               ("gallery.distance", "inf"), ("splits.duplicate_distance", "inf"), ("camera.window_scale", "inf"), ("face.roi_scale", "nan"))],
           ("config-binary", ["--config", f"{F}/binary.toml", "--out", T], "binary file"),
           ("config-latin1", ["--config", f"{F}/latin1.toml", "--out", T], "not UTF-8"),
           ("config-nested", ["--config", f"{F}/nested.toml", "--out", T], "too deeply"),
           ("config-folder", ["--config", F, "--out", T], "not found"),
           ("scenario-binary", [*SWEEP, "--set", f"scene.scenario={F}/binary.toml"], "binary file"),
           ("scenario-latin1", [*SWEEP, "--set", f"scene.scenario={F}/latin1.toml"], "not UTF-8"),
           ("scenario-nested", [*SWEEP, "--set", f"scene.scenario={F}/nested.toml"], "too deeply"),
           ("out-is-version", ["--config", str(SMOKE), "--out", V], "inside the dataset version"),
           ("out-in-version", ["--config", str(SMOKE), "--out", f"{V}/shards"], "inside the dataset version"),
           ("out-under-file", ["--config", str(SMOKE), "--out", f"{F}/a-file/data"], "is a file, not a folder"),
           ("humans-missing", [*SWEEP, "--humans", f"{F}/nobody"], "human pack"),
           ("out-newline", ["--config", str(SMOKE), "--out", f"{T}/a\nb", "--no-progress"], "control character"),
           ("out-tab", ["--config", str(SMOKE), "--out", f"{T}/a\tb", "--no-progress"], "control character")),
    *cases("labels", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("missing-value", ["--data"], "expected one argument"),
           ("empty-method", [*DATA_ARGS, "--method", ""], "names no method"), ("comma-method", [*DATA_ARGS, "--method", ","], "names no method"),
           ("unknown-method", [*DATA_ARGS, "--method", "zz"], "unknown method"),
           *[(f"spec-{Path(n).stem}", [*DATA_ARGS, "--spec", f"{F}/{n}"], needle) for n, needle in (
               ("ds-threshold-inf.toml", "threshold"), ("ds-threshold-nan.toml", "threshold"), ("ds-threshold--1.toml", "threshold"),
               ("ec-sigma-inf.toml", "sigma"), ("ec-sigma-nan.toml", "sigma"), ("ec-sigma-0.toml", "sigma"),
               ("ec-none_threshold-nan.toml", "none_threshold"), ("ec-none_threshold-inf.toml", "none_threshold"),
               ("ec-window-0.toml", "window"), ("ec-smoothing-2.toml", "smoothing"), ("ec-border-4.toml", "no interior"),
               ("ec-border--1.toml", "border"), ("binary.toml", "binary file"), ("latin1.toml", "not UTF-8"), ("nested.toml", "too deeply"))]),
    *cases("card", ("no-subcommand", [], "required"), ("unknown-subcommand", ["bogus"], "invalid choice"),
           ("unknown-flag", ["card", "--bogus"], "unrecognized arguments"),
           ("viewer-scenes", ["card", *DATA_ARGS, "--viewer-scenes", "-1"], "--viewer-scenes"),
           ("dist-is-version", ["publish", *DATA_ARGS, "--dist", V], "inside the dataset version"),
           ("dist-in-version", ["publish", *DATA_ARGS, "--dist", f"{V}/dist"], "inside the dataset version"),
           ("dist-under-file", ["publish", *DATA_ARGS, "--dist", f"{F}/a-file/dist"], "is a file, not a folder"),
           ("versions-missing-root", ["versions", "--root", f"{F}/nowhere"], "is not a folder")),
    *cases("train", ("no-labels", [], "required: --labels"), ("bad-int", ["--labels", "ec", "--epochs", "x"], "invalid int"),
           ("bad-backbone", ["--labels", "ec", "--backbone", "vgg"], "invalid choice"),
           *[(f"{flag}-{value}", [*TRAIN, flag, value], re.escape(flag)) for flag, value in (
               ("--lr", "nan"), ("--lr", "inf"), ("--lr", "-1"), ("--depth-weight", "inf"), ("--depth-weight", "nan"),
               ("--max-score", "nan"), ("--max-score", "inf"), ("--batch-size", "0"), ("--epochs", "0"), ("--workers", "-1"),
               ("--seed", "-1"), ("--replay-steps", "0"), ("--device", "bogus"), ("--device", "cuda:x"))],
           ("input-size", [*TRAIN, "--input-size", "8", "8"], "--input-size"),
           ("name-escapes", [*TRAIN, "--name", "../escaped"], "single folder name"),
           ("name-nested", [*TRAIN, "--name", "a/b"], "single folder name"), ("name-dot", [*TRAIN, "--name", "."], "single folder name"),
           ("name-empty", [*TRAIN, "--name", ""], "single folder name"),
           ("out-in-version", ["--labels", "ec", "--data", V, "--out", f"{V}/runs"], "inside the dataset version"),
           ("out-under-file", ["--labels", "ec", "--data", V, "--out", f"{F}/a-file/runs"], "is a file, not a folder"),
           ("unknown-column", ["--labels", "zz", "--data", V, "--out", T, "--no-progress"], "zz"),
           *[(f"resume-{kind}", ["--labels", "ec", "--data", V, "--out", f"{F}/resume-{kind}", "--name", "run", "--resume",
                                 "--backbone", "mobilenet_v3_small", "--no-progress"], "cannot resume" if kind == "mismatched-weights" else needle)
             for kind, _, needle in BAD_CHECKPOINTS if kind != "folder"]),
    *cases("eval", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("bad-int", ["--episodes", "x"], "invalid int"),
           ("bad-choice", ["--start", "nowhere"], "invalid choice"),
           *[(f"step-size-{v}", [*EVAL, "--step-size", v], "--step-size") for v in ("nan", "inf", "-0.02", "0")],
           *[(f"{flag}-{value}", [*EVAL, flag, value], re.escape(flag)) for flag, value in (
               ("--episodes", "0"), ("--steps", "0"), ("--workers", "0"), ("--redraws", "-1"), ("--seed", "-1"), ("--media", "-1"))],
           ("media-past-episodes", [*EVAL, "--episodes", "2", "--media", "3"], r"--media 3 is out of range"),
           ("empty-policies", [*EVAL, "--policies", ","], "unknown policies"),
           ("scenario-with-quotes", [*EVAL, "--scenario", f"{F}/it's \"x\".toml"], r'files/it\\?.s "x"\.toml.* not found'),
           ("out-in-version", [*EVAL, "--out", f"{V}/eval"], "inside the dataset version"),
           ("out-under-file", [*EVAL, "--out", f"{F}/a-file/eval"], "is a file, not a folder"),
           *[(f"checkpoint-{kind}", ["--checkpoint", f"{F}/{file}", "--data", V, "--policies", "stay,model", "--episodes", "1",
                                     "--out", f"{T}/eval", "--no-progress"], needle) for kind, file, needle in BAD_CHECKPOINTS]),
    *cases("replay", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("bad-int", ["--steps", "x"], "invalid int"),
           ("float-steps", ["--steps", "1.5"], "invalid int"), ("steps-0", [*REPLAY, "--steps", "0"], "--steps"),
           ("workers", [*REPLAY, "--workers", "-1"], "--workers"), ("seed", [*REPLAY, "--seed", "-1"], "--seed"),
           ("split", [*REPLAY, "--split", "bogus"], "--split"), ("empty-policies", [*REPLAY, "--policies", ","], "names no policy"),
           ("media", [*REPLAY, "--media", "-1"], "--media"), ("media-labels", [*REPLAY, "--media", "1", "--media-labels", "nosuch"], "--media-labels"),
           ("out-is-version", [*DATA_ARGS, "--out", V], "inside the dataset version"),
           ("out-in-version", [*DATA_ARGS, "--out", f"{V}/replay"], "inside the dataset version"),
           ("out-under-file", [*DATA_ARGS, "--out", f"{F}/a-file/replay"], "is a file, not a folder"),
           *[(f"checkpoint-{kind}", ["--checkpoint", f"{F}/{file}", *REPLAY, "--policies", "stay,model"], needle)
             for kind, file, needle in BAD_CHECKPOINTS]),
    *cases("policy", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("bad-choice", ["--recipe", "gpu9"], "invalid choice"),
           ("bad-int", ["--epochs", "x"], "invalid int"), ("epochs-0", [*POLICY, "--epochs", "0"], "--epochs"),
           ("episodes-0", [*POLICY, "--episodes", "0"], "--episodes"), ("name-escapes", [*POLICY, "--name", "../x"], "single folder name"),
           ("name-empty", [*POLICY, "--name", ""], "single folder name"), ("labels-bad", [*POLICY, "--labels", "a b"], "--labels"),
           ("runs-in-version", ["--config", str(SMOKE), "--out", f"{T}/data", "--runs", f"{V}/runs"], "inside the dataset version"),
           ("out-in-version", ["--config", str(SMOKE), "--out", f"{V}/data", "--runs", f"{T}/runs"], "inside the dataset version"),
           ("config-binary", ["--config", f"{F}/binary.toml", "--out", f"{T}/data", "--runs", f"{T}/runs"], "binary file"),
           ("labels-unknown", [*POLICY, "--recipe", "cpu", "--labels", "nosuch"], "no such label column"),  # a label recipe
           ("labels-trial", [*POLICY, "--labels", "ec"], "takes no --labels")),  # the default trial recipe reads no labels
    *cases("experiments", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("bad-int", ["--max-steps", "x"], "invalid int"),
           ("bad-choice", ["--recipe", "x"], "invalid choice"),
           *[(f"{flag}-{value}", [*EXPERIMENTS, flag, value], re.escape(flag)) for flag, value in (
               ("--batch-size", "0"), ("--labels", ","), ("--labels", "zz"), ("--max-steps", "0"), ("--episodes", "-1"),
               ("--device", "bogus"), ("--backbone", "vgg"), ("--eval-workers", "0"), ("--steps", "0"), ("--seed", "-1"))],
           ("out-in-version", [*EXPERIMENTS, "--out", f"{V}/exp"], "inside the dataset version")),
    *cases("compare", ("unknown-flag", ["x", "--out", T, "--bogus"], "unrecognized arguments"), ("no-out", [f"{F}/cmp-summary-text"], "--out"),
           ("missing", [f"{F}/nowhere", "--out", T], "is missing"),
           *[(kind, [f"{F}/cmp-{kind}", "--out", T], needle) for kind, needle in (
               ("summary-binary", "binary file"), ("summary-text", "not valid JSON"), ("summary-list", "holds a list"),
               ("episodes-garbage", "not an episodes table"), ("episodes-empty", "not an episodes table"),
               ("episodes-foreign", "not an episodes table"))],
           ("out-in-version", [f"{F}/cmp-summary-text", "--out", f"{V}/cmp"], "inside the dataset version")),
    *cases("checkpoint", ("no-trust", ["convert", CK, f"{T}/new.pt"], "--trust"),
           *[(f"trust-{kind}", ["convert", f"{F}/{file}", f"{T}/new.pt", "--trust"], needle) for kind, file, needle in (
               ("text", "text.pt", "not a checkpoint of activeface-train"), ("truncated", "truncated.pt", "not a checkpoint|unreadable checkpoint"),
               ("garbage", "garbage.pt", "not a checkpoint of activeface-train"), ("missing", "nothing.pt", "no checkpoint there"),
               ("damaged-zip", "zip.pt", "unreadable checkpoint"))],
           ("target-in-version", ["convert", CK, f"{V}/new.pt", "--trust"], "inside the dataset version"),
           ("target-newline", ["convert", CK, f"{T}/a\nb/new.pt", "--trust"], "control character")),
    *cases("humans", ("unknown-flag", ["--bogus"], "unrecognized arguments"), ("nothing", [], "pass --from"),
           ("binary-proto", ["--from", f"{F}/binary-checkout", "--out", f"{T}/deep/er/pack"], "binary file"),
           ("no-protos", ["--from", F, "--out", f"{T}/pack"], "no human_XX_standing.proto"),
           ("out-in-version", ["--from", f"{F}/binary-checkout", "--out", f"{V}/pack"], "inside the dataset version"),
           ("hash-missing", ["--hash", f"{F}/nowhere"], "human pack not found"),
           ("warm-and-hash", ["--warm", "--hash", F], "take no")),
]


def fill(argv: tuple[str, ...], workspace: Path, out: Path) -> list[str]:
    values = {V: str(workspace / "version"), CK: str(workspace / "runs" / "tiny" / "best.pt"), F: str(workspace / "files"), T: str(out)}
    filled = []
    for arg in argv:
        for key, value in values.items():
            arg = arg.replace(key, value)
        filled.append(arg)
    return filled


def plant_resume_checkpoints(workspace: Path) -> None:
    """files/resume-<kind>/run/last.pt: a run folder whose last.pt is the bad file (train --resume reads it)."""
    for kind, file, _ in BAD_CHECKPOINTS:
        run = workspace / "files" / f"resume-{kind}" / "run"
        if kind != "folder" and not run.exists():
            run.mkdir(parents=True)
            shutil.copyfile(workspace / "files" / file, run / "last.pt")


@pytest.mark.parametrize("name, case", MATRIX)
def test_hostile_input_gives_one_error_line_and_changes_nothing(name, case, workspace, tmp_path, capsys):
    plant_resume_checkpoints(workspace)
    out = tmp_path / "out"
    before = snapshot(workspace)
    code, stdout, err = run_command(name, fill(case.argv, workspace, out), capsys)
    assert_refused(code, err, case.needle)
    assert snapshot(workspace) == before
    assert not out.exists() or not any(out.rglob("*")), sorted(out.rglob("*"))
    assert not (workspace / "PWNED").exists(), "a checkpoint ran its payload"
    assert not (workspace / "escaped").exists() and not (workspace / "files" / "escaped").exists()


def test_the_matrix_covers_every_command_with_at_least_150_cases():
    assert len(MATRIX) + len(CTRL_C) + len(ENV_CASES) + len(VERSION_CASES) + len(READ_ONLY) >= 150
    assert {p.values[0] for p in MATRIX} == set(COMMANDS)


# ---------------------------------------------------------------- Ctrl-C: one line, exit 130, in every command

CTRL_C = [pytest.param(name, id=name) for name in COMMANDS]
PARSED = {"train": ["--labels", "ec"], "card": ["verify"], "compare": ["x", "--out", "y"],
          "checkpoint": ["convert", "a", "b"]}  # argv that parses, where [] does not


@pytest.mark.parametrize("name", CTRL_C)
def test_ctrl_c_prints_one_line_and_exits_130(name, monkeypatch, capsys):
    module = command(name)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(module, "execute", interrupted)
    code, _, err = run_command(name, PARSED.get(name, []), capsys)
    assert_refused(code, err, "rerun", status=130, head="interrupted: ")


# ---------------------------------------------------------------- damaged files inside the version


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


# ---------------------------------------------------------------- checkpoint payloads: no command runs planted code


def test_the_planted_payload_is_live(workspace, tmp_path):
    """The control: the evil checkpoint does run its payload when fully unpickled (so the tests below can fail)."""
    import torch

    marker = workspace / "PWNED"
    torch.load(workspace / "files" / "evil.pt", weights_only=False)
    assert marker.read_text() == "payload ran"
    marker.unlink()


def test_no_command_or_policy_runs_a_planted_payload(workspace, tmp_path, capsys):
    evil = str(workspace / "files" / "evil.pt")
    version = str(workspace / "version")
    exp = tmp_path / "exp"
    (exp / "ec-depth").mkdir(parents=True)
    shutil.copyfile(evil, exp / "ec-depth" / "last.pt")  # experiments resumes the configuration from it
    runs = [("replay", ["--data", version, "--checkpoint", evil, "--policies", "stay,model", "--out", str(tmp_path / "r"), "--no-progress"]),
            ("eval", ["--checkpoint", evil, "--policies", "stay,model", "--episodes", "1", "--out", str(tmp_path / "e"), "--no-progress"]),
            ("experiments", ["--data", version, "--labels", "ec", "--episodes", "0", "--max-steps", "1", "--backbone", "mobilenet_v3_small",
                             "--out", str(exp)])]
    for name, argv in runs:
        code, _, err = run_command(name, argv, capsys)
        assert_refused(code, err, "refused.*could run code")
        assert not (workspace / "PWNED").exists(), f"{name} ran the payload"

    from core.errors import UserError
    from training.live.policies import make_policy
    from training.policies.crop import ModelPolicy

    for build in (lambda: make_policy("model", checkpoint=evil), lambda: ModelPolicy(evil, soft=True)):  # the evaluator's and env's
        with pytest.raises(UserError, match="could run code"):
            build()
    assert not (workspace / "PWNED").exists()


def test_a_safe_checkpoint_still_drives_every_reader(workspace, tmp_path, capsys):
    good = str(workspace / "runs" / "tiny" / "best.pt")
    code, _, err = run_command("replay", ["--checkpoint", good, "--policies", "stay,model", "--steps", "2", "--out", str(tmp_path / "r"),
                                          "--no-progress"], capsys)
    assert code == 0, err
    assert "model" in json.loads((tmp_path / "r" / "summary.json").read_text())["results"]["interior"]["detected"]


def test_a_trusted_old_checkpoint_converts_to_a_safe_one(workspace, tmp_path, capsys):
    import torch

    from training.net.checkpoint import load_checkpoint, main

    old = tmp_path / "old.pt"
    state = torch.load(workspace / "runs" / "tiny" / "best.pt", weights_only=True)
    torch.save({**state, "config": {**state["config"], "out": Path("runs")}}, old)  # a Path: plain data only after conversion
    with pytest.raises(Exception, match="activeface-checkpoint convert"):
        load_checkpoint(old)
    code, _, err = run_command_main(main, ["convert", str(old), str(tmp_path / "new.pt")], capsys)
    assert_refused(code, err, "--trust")
    code, _, err = run_command_main(main, ["convert", str(old), str(tmp_path / "new.pt"), "--trust"], capsys)
    assert code == 0, err
    assert load_checkpoint(tmp_path / "new.pt")["config"]["out"] == "runs"


def run_command_main(main, argv, capsys):
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_an_sb3_agent_is_read_as_weights_only(tmp_path):
    """`training.sb3:Agent` never unpickles the archive's data entry: a payload planted there does not run."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from core.errors import UserError
    from training.sb3 import Agent, agent_spaces

    class Still(gym.Env):
        def __init__(self):
            self.observation_space, self.action_space = agent_spaces()

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            return self.observation_space.sample(), {}

        def step(self, action):
            return self.observation_space.sample(), 0.0, False, True, {}

    model = PPO("MultiInputPolicy", Still(), n_steps=64, batch_size=64, device="cpu", seed=0)
    path = tmp_path / "agent.zip"
    model.save(path)
    obs = Still().observation_space.sample()
    assert Agent(str(path)).policy.predict(obs, deterministic=True)[0] == model.predict(obs, deterministic=True)[0]

    import base64
    import pickle

    marker = tmp_path / "PWNED"
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.namelist():
            data = src.read(item)
            if item == "data":
                meta = json.loads(data)
                meta["observation_space"][":serialized:"] = base64.b64encode(pickle.dumps(Payload(marker))).decode()
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    Agent(str(evil))
    assert not marker.exists()
    with contextlib.suppress(Exception):  # the control: SB3's own loader runs it (then trips over its result)
        PPO.load(evil, device="cpu")
    assert marker.exists()
    (tmp_path / "text.zip").write_text("not an agent")
    with pytest.raises(UserError, match="not a loadable PPO agent"):
        Agent(str(tmp_path / "text.zip"))


# ---------------------------------------------------------------- the env

ENV_CASES = [
    pytest.param({"steps": 0}, "steps", id="steps-0"), pytest.param({"steps": 1.5}, "steps", id="steps-float"),
    pytest.param({"steps": True}, "steps", id="steps-bool"), pytest.param({"max_redraws": -1}, "max_redraws", id="redraws-negative"),
    pytest.param({"step_size": -0.02}, "step_size", id="step-size-negative"), pytest.param({"step_size": 0.0}, "step_size", id="step-size-0"),
    pytest.param({"step_size": float("nan")}, "step_size", id="step-size-nan"),
    pytest.param({"step_size": float("inf")}, "step_size", id="step-size-inf"), pytest.param({"actions": "x"}, "actions", id="actions"),
    pytest.param({"reward": "x"}, "reward", id="reward"), pytest.param({"start": "x"}, "start", id="start"),
    pytest.param({"render_mode": "human"}, "render_mode", id="render-mode"),
    pytest.param({"data": "/nonexistent/version"}, "make dataset", id="no-version"),
]


@pytest.mark.parametrize("kwargs, needle", ENV_CASES)
def test_the_env_refuses_bad_arguments_with_one_message(kwargs, needle, workspace):
    from core.errors import UserError
    from training.env import ActiveFaceEnv

    with pytest.raises(UserError, match=needle) as caught:
        ActiveFaceEnv(**{"data": str(workspace / "version"), **kwargs})
    assert "\n" not in str(caught.value)


@pytest.mark.slow
def test_the_env_refuses_bad_actions_and_steps_past_the_end(workspace):
    import numpy as np

    from core.errors import UserError
    from training.env import ActiveFaceEnv

    env = ActiveFaceEnv(str(workspace / "version"), steps=1)
    multi = ActiveFaceEnv(str(workspace / "version"), steps=1, actions="multi")
    try:
        with pytest.raises(UserError, match="before reset"):
            env.step(0)
        env.reset(seed=0)
        for action in (1.0, np.float32(2), True, 9, -1, "1"):
            with pytest.raises(UserError, match="integer actions only"):
                env.step(action)
        env.step(0)
        with pytest.raises(UserError, match="truncated"):
            env.step(0)
        multi.reset(seed=0)
        for action in ([1.5, 0.2], np.array([1.0, 1.0]), [3, 0]):
            with pytest.raises(UserError, match="integer actions only"):
                multi.step(action)
        multi.step(np.array([1, 1]))
    finally:
        env.close()
        multi.close()


# ---------------------------------------------------------------- sweeps: a lock, and nothing half-written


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
        assert config.output_root() == tmp_path / name and config.humans_dir() == tmp_path / name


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


# ---------------------------------------------------------------- read-only folders (a tmpfs remounted read-only, as root in CI)


@pytest.fixture(scope="module")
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
    info.counts = {k: v for k, v in info.counts.items() if k != "scenes_train"}  # what splits.train_scenes = 0 sweeps
    assert "WARNING: this version has no train scenes" in no_train_warning(info)
