"""activeface-rl, the grid env and the checkpoint rows found on main: one `error:` line, exit 2, nothing written."""

from __future__ import annotations

import pytest

from tests.hostile.common import assert_refused, run_command, snapshot


def run_rl(argv, capsys):
    from training.rl.cli import main

    capsys.readouterr()
    code = main(argv)
    return code, *capsys.readouterr()

CHECKPOINTS = ["evil.pt", "evil-os.pt", "foreign.pt", "text.pt", "empty.pt", "garbage.pt", "truncated.pt", "zip.pt", "folder.pt",
               "legacy.pt", "missing.pt"]


@pytest.fixture(scope="module")
def legacy(workspace):
    """files/legacy.pt: a checkpoint in torch's old non-zip pickle format."""
    import torch

    path = workspace / "files" / "legacy.pt"
    if not path.exists():
        torch.save({"kind": "trial", "args": {}}, path, _use_new_zipfile_serialization=False)
    return path


@pytest.mark.parametrize("method", ["memory", "finetune"])
@pytest.mark.parametrize("name", CHECKPOINTS)
def test_rl_refuses_every_bad_checkpoint_in_one_line(workspace, legacy, tmp_path, capsys, method, name):
    before = snapshot(workspace)
    out = tmp_path / "out"
    code, _, err = run_rl([method, "--data", str(workspace / "version"), "--checkpoint", str(workspace / "files" / name),
                                      "--out", str(out), "--no-progress"], capsys)
    assert_refused(code, err, "checkpoint|trial")
    assert not out.exists() and not (workspace / "PWNED").exists() and snapshot(workspace) == before


def test_rl_refuses_a_train_py_checkpoint_and_a_missing_version(workspace, tmp_path, capsys):
    tiny = str(workspace / "runs" / "tiny" / "best.pt")
    for argv, needle in ((["memory", "--data", str(workspace / "version"), "--checkpoint", tiny], "trial"),
                         (["memory", "--data", str(tmp_path / "nowhere"), "--checkpoint", tiny], "make dataset"),
                         (["ppo", "--data", str(tmp_path / "nowhere")], "make dataset"),
                         (["ppo", "--data", str(workspace / "version"), "--timesteps", "5"], "at least one rollout"),
                         (["memory", "--data", str(workspace / "version"), "--checkpoint", tiny, "--steps", "0"], "--steps 0"),
                         (["fly"], "invalid choice")):
        code, _, err = run_rl(argv + ["--out", str(tmp_path / "out")] if argv[0] != "fly" else argv, capsys)
        assert_refused(code, err, needle)
        assert not (tmp_path / "out").exists()


def test_a_legacy_pickle_checkpoint_is_one_line_without_torch_s_warning(workspace, legacy, tmp_path, capsys):
    for name, argv in (("eval", ["--checkpoint", str(legacy), "--policies", "stay,model", "--episodes", "1", "--out", str(tmp_path / "e"),
                                 "--no-progress"]),
                       ("replay", ["--data", str(workspace / "version"), "--checkpoint", str(legacy), "--policies", "stay,model",
                                   "--out", str(tmp_path / "r"), "--no-progress"])):
        code, _, err = run_command(name, argv, capsys)
        assert_refused(code, err, "zip archive|checkpoint")
        assert "UserWarning" not in err and not (tmp_path / "e").exists() and not (tmp_path / "r").exists()


@pytest.mark.parametrize("name", ["run\nname", "tab\tname", "bell\x07", "del\x7f"])
def test_a_run_name_with_a_control_character_is_refused_and_creates_nothing(workspace, tmp_path, capsys, name):
    code, _, err = run_command("train", ["--labels", "ec", "--data", str(workspace / "version"), "--out", str(tmp_path / "runs"),
                                         "--name", name, "--max-steps", "1", "--no-progress"], capsys)
    assert_refused(code, err, "control character")
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())


GRID_CASES = [
    pytest.param({"steps": 0}, "steps", id="steps-0"), pytest.param({"steps": True}, "steps", id="steps-bool"),
    pytest.param({"split": "test"}, "split", id="split"), pytest.param({"start": "any"}, "start", id="start"),
    pytest.param({"actions": "x"}, "actions", id="actions"), pytest.param({"reward": "x"}, "reward", id="reward"),
    pytest.param({"size": (8, 8)}, "size", id="size-small"), pytest.param({"size": "big"}, "size", id="size-text"),
    pytest.param({"border": -1}, "border", id="border"), pytest.param({"data": "/nonexistent/version"}, "make dataset", id="no-version"),
]


@pytest.mark.parametrize("kwargs, needle", GRID_CASES)
def test_the_grid_env_refuses_bad_arguments_with_one_message(kwargs, needle, workspace):
    from core.errors import UserError
    from training.rl.grid_env import ActiveFaceGridEnv, GridVectorEnv

    for make in (ActiveFaceGridEnv, GridVectorEnv):
        with pytest.raises(UserError, match=needle) as caught:
            make(**{"data": str(workspace / "version"), **kwargs})
        assert "\n" not in str(caught.value)
    with pytest.raises(UserError, match="num_envs"):
        GridVectorEnv(str(workspace / "version"), num_envs=0)
