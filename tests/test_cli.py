"""Every command line: an installed entry point, a `--help` that imports nothing heavy, and user
errors from each layer it touches printed as one `error:` line with exit status 2 (no traceback)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tomllib

import pytest

from tests.conftest import REPO, SMOKE

SCRIPTS = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
# imported on first use only: each costs 0.2-3 s, and --help needs none of them
HEAVY = ("torch", "torchvision", "cv2", "mujoco", "dlib", "webdataset", "matplotlib", "datasets", "ray", "trimesh")


def test_every_command_line_module_is_an_entry_point():
    mains = {str(p.relative_to(REPO).with_suffix("")).replace("/", ".") for package in ("pipelines", "labelers", "datacards", "training")
             for p in (REPO / package).rglob("*.py") if 'if __name__ == "__main__"' in p.read_text()}
    assert mains == {target.split(":")[0] for target in SCRIPTS.values()}


# commands whose options are typed settings (core.settings), with the arguments their parser requires
TYPED = {"activeface-dataset": ({}, []), "activeface-labels": ({}, []), "activeface-train": ({"labels": "ec"}, ["--labels", "ec"]),
         "activeface-eval": ({}, []), "activeface-replay": ({}, []), "activeface-assets": ({}, []), "activeface-humans": ({}, []),
         "activeface-ppo": ({"data": "d"}, ["--data", "d"]), "activeface-compare": ({"sources": ["a"], "out": "o"}, ["a", "--out", "o"]),
         "activeface-policy": ({}, []), "activeface-experiments": ({}, []),
         "activeface-trial": ({"data": "d", "out": "o"}, ["--data", "d", "--out", "o"]),
         "activeface-checkpoint": ({"source": "a", "target": "b"}, ["convert", "a", "b"])}


def test_every_command_takes_typed_settings():
    """Every entry point but the card's and activeface-rl's (typed per subcommand below) makes its flags from one settings class."""
    assert set(TYPED) == set(SCRIPTS) - {"activeface-card", "activeface-rl"}


def test_each_rl_subcommand_makes_its_flags_from_its_settings():
    import dataclasses

    from core.settings import flag_of, from_namespace, options_of
    from training.rl.cli import COMMANDS, get_args_parser

    parser = get_args_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(sub.choices) == set(COMMANDS) == {"memory", "finetune", "ppo"}
    for name, (cls, _, _) in COMMANDS.items():
        required = {f.name: "x" for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING}
        argv = [name] + [a for k in required for a in (flag_of(next(f for f in dataclasses.fields(cls) if f.name == k)), "x")]
        parsed = vars(parser.parse_args(argv))
        parsed.pop("command")
        assert from_namespace(cls, argparse.Namespace(**parsed)) == cls(**required)
        flags = {s for a in sub.choices[name]._actions for s in a.option_strings} - {"-h", "--help"}
        assert flags == {flag_of(f) for f in options_of(cls)} and options_of(cls) == list(dataclasses.fields(cls))


@pytest.mark.parametrize("script", sorted(TYPED))
def test_typed_commands_make_their_flags_from_their_settings(script):
    """The parser is made from the settings' fields, so its defaults are theirs and every field is a flag."""
    import dataclasses
    import importlib

    from core.settings import flag_of, from_namespace, options_of

    module = importlib.import_module(SCRIPTS[script].split(":")[0])
    parser = module.get_args_parser()
    required, argv = TYPED[script]
    assert from_namespace(module.SETTINGS, parser.parse_args(argv)) == module.SETTINGS(**required)
    actions = [a for a in parser._actions if not isinstance(a, argparse._SubParsersAction)]
    for sub in (a for a in parser._actions if isinstance(a, argparse._SubParsersAction)):  # activeface-checkpoint convert
        actions += [a for p in sub.choices.values() for a in p._actions]
    flags = {s for action in actions for s in action.option_strings} - {"-h", "--help"}
    positional = {a.dest for a in actions if not a.option_strings and not isinstance(a, argparse._SubParsersAction)}
    assert positional == {f.name for f in options_of(module.SETTINGS) if f.metadata["positional"]}
    assert flags == {flag_of(f) for f in options_of(module.SETTINGS) if not f.metadata["positional"]} and options_of(module.SETTINGS) == list(dataclasses.fields(module.SETTINGS))


def test_each_card_subcommand_is_made_from_its_settings():
    from core.settings import from_namespace
    from datacards.cli import SUBCOMMANDS, get_args_parser

    parser = get_args_parser()
    for name, (settings, _, _) in SUBCOMMANDS.items():
        argv = [name] + (["a", "b"] if name == "diff" else [])
        given = {"a": "a", "b": "b"} if name == "diff" else {}
        assert from_namespace(settings, parser.parse_args(argv)) == settings(**given)


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_help_answers_without_importing_heavy_libraries(script):
    module, function = SCRIPTS[script].split(":")
    code = (f"import sys\nfrom {module} import {function}\ntry:\n    {function}(['--help'])\nexcept SystemExit as e:\n    code = e.code\n"
            f"print('\\n' + __import__('json').dumps([code, sorted(m for m in {HEAVY!r} if m in sys.modules)]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert done.returncode == 0, done.stderr
    status, heavy = json.loads(done.stdout.strip().splitlines()[-1])
    assert status == 0 and "usage:" in done.stdout
    assert heavy == [], f"{script} --help imports {heavy}; move the import to where it is used"


def one_error(capsys, code: int, needle: str) -> None:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, err
    assert "Traceback" not in err and [line for line in lines if line.startswith("error: ")] == lines[-1:], err
    assert needle in lines[-1], err


def entry(script: str):
    module, function = SCRIPTS[script].split(":")
    return getattr(__import__(module, fromlist=[function]), function)


# (script, argv, what the message names): argv may use {tmp}; each row is a user error of one layer
FAST_ERRORS = [
    ("activeface-assets", ["--seed", "-1", "--out", "{tmp}/pool"], "--seed"),  # core: argument range
    ("activeface-dataset", ["--config", "{tmp}/none.toml"], "not found"),  # core: TOML reading
    ("activeface-dataset", ["--config", str(SMOKE), "--set", "grid.cols=0", "--out", "{tmp}"], "grid.cols"),  # pipelines: config
    ("activeface-dataset", ["--config", str(SMOKE), "--set", "scene.scenario=mars", "--out", "{tmp}"], "unknown scenario"),  # assets
    ("activeface-dataset", ["--config", str(SMOKE), "--humans", "{tmp}/nobody", "--out", "{tmp}"], "human pack"),  # assets
    ("activeface-labels", ["--data", "{tmp}/none"], "make dataset"),  # schemas: no version
    ("activeface-labels", ["--data", "{tmp}/none", "--method", "xx"], "make dataset"),
    ("activeface-card", ["card", "--data", "{tmp}/none"], "make dataset"),  # schemas
    ("activeface-rl", ["memory", "--data", "{tmp}/none", "--checkpoint", "{tmp}/c.pt", "--out", "{tmp}/o"], "make dataset"),
    ("activeface-card", ["diff", "{tmp}/a", "{tmp}/b"], "make dataset"),
    ("activeface-train", ["--labels", "ec", "--lr", "0", "--data", "{tmp}"], "--lr"),  # core: argument range
    ("activeface-train", ["--labels", "ec", "--data", "{tmp}/none"], "make dataset"),  # schemas
    ("activeface-eval", ["--policies", "teleport", "--data", "{tmp}"], "unknown policies"),  # training: arguments
    ("activeface-eval", ["--checkpoint", "{tmp}/none.pt", "--policies", "stay"], "none.pt"),  # training: checkpoint
    ("activeface-eval", ["--policies", "stay", "--data", "{tmp}/none"], "make dataset"),  # schemas
    ("activeface-replay", ["--steps", "0", "--data", "{tmp}"], "--steps"),  # training: arguments
    ("activeface-replay", ["--data", "{tmp}/none"], "make dataset"),  # schemas
    ("activeface-policy", ["--config", "{tmp}/none.toml", "--out", "{tmp}", "--runs", "{tmp}"], "not found"),  # pipelines: config
    ("activeface-experiments", ["--data", "{tmp}/none", "--episodes", "0", "--out", "{tmp}/x"], "make dataset"),  # a stage's user error
    ("activeface-trial", ["--data", "{tmp}/none", "--out", "{tmp}/x"], "make dataset"),  # schemas
    ("activeface-trial", ["--data", "{tmp}", "--out", "{tmp}/x", "--inputs", "rgb,true_score"], "privileged"),  # schemas: inputs
]


@pytest.mark.parametrize("script,argv,needle", FAST_ERRORS, ids=[f"{s}-{n}" for s, _, n in FAST_ERRORS])
def test_user_errors_are_one_line_and_exit_2(script, argv, needle, tmp_path, capsys):
    one_error(capsys, entry(script)([a.format(tmp=tmp_path) for a in argv]), needle)


def test_missing_face_models_are_a_missing_install_not_a_disk_problem(tmp_path, capsys, monkeypatch):
    from pipelines.face import backends

    def missing():
        raise backends.FaceModelError("package face-recognition-models is not installed; run `make setup`")

    monkeypatch.setattr(backends, "model_dir", missing)
    one_error(capsys, entry("activeface-dataset")(["--config", str(SMOKE), "--out", str(tmp_path), "--no-progress"]), "make setup")


@pytest.mark.slow
def test_errors_of_the_layers_behind_a_version(smoke_copy, tmp_path, capsys, monkeypatch):
    """Errors that need a real version: labels, face/assets (a missing human pack in the evaluator), datacards."""
    data = str(smoke_copy)
    one_error(capsys, entry("activeface-labels")(["--data", data, "--method", "xx"]), "unknown method 'xx'")  # labelers
    one_error(capsys, entry("activeface-card")(["publish", "--data", data, "--dist", str(tmp_path), "--push", "not a repo"]),
              "hub repo id")  # datacards: publishing refuses before writing anything
    one_error(capsys, entry("activeface-train")(["--labels", "zz", "--data", data, "--out", str(tmp_path)]), "labels")  # training data
    one_error(capsys, entry("activeface-eval")(["--data", data, "--policies", "stay", "--scenario", "mars",
                                                "--out", str(tmp_path)]), "unknown scenario")  # assets: scenario
    info = smoke_copy / "info.json"  # as if swept on a pack folder that is gone (generated humans are made again)
    edited = json.loads(info.read_text())
    edited["config"]["assets"]["humans"] = str(tmp_path / "nobody")
    info.write_text(json.dumps(edited))
    one_error(capsys, entry("activeface-eval")(["--data", data, "--policies", "stay", "--episodes", "1", "--workers", "1",
                                                "--out", str(tmp_path)]), "human pack")  # assets: the human pack
