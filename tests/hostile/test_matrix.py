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

import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import SMOKE
from tests.hostile.common import (
    CK,
    COMMANDS,
    F,
    T,
    V,
    assert_refused,
    command,
    fill,
    run_command,
    snapshot,
)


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
           ("rerun-scenes", ["rerun", *DATA_ARGS, "--scenes", "0"], "--scenes 0"),
           ("rerun-not-rrd", ["rerun", *DATA_ARGS, "--out", f"{T}/scenes.txt"], "must name a .rrd file"),
           ("rerun-out-in-version", ["rerun", *DATA_ARGS, "--out", f"{V}/sub/scenes.rrd"], "inside the dataset version"),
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
               ("--episodes", "0"), ("--steps", "0"), ("--workers", "0"), ("--redraws", "-1"), ("--seed", "-1"), ("--media", "-1"),
               ("--rerun", "-1"))],
           ("media-past-episodes", [*EVAL, "--episodes", "2", "--media", "3"], r"--media 3 is out of range"),
           ("rerun-past-episodes", [*EVAL, "--episodes", "2", "--rerun", "3"], r"--rerun 3 is out of range"),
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
           ("media", [*REPLAY, "--media", "-1"], "--media"), ("rerun", [*REPLAY, "--rerun", "-1"], "--rerun -1"), ("media-labels", [*REPLAY, "--media", "1", "--media-labels", "nosuch"], "--media-labels"),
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
    from tests.hostile.test_env import ENV_CASES
    from tests.hostile.test_read_only import READ_ONLY
    from tests.hostile.test_version_files import VERSION_CASES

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
