"""Checkpoint payloads: no command or policy runs planted code; safe and converted checkpoints still work."""

from __future__ import annotations

import contextlib
import json
import shutil
import zipfile
from pathlib import Path

import pytest

from tests.hostile.common import (
    Payload,
    assert_refused,
    run_command,
)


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

    from training.checkpoint_cli import main
    from training.net.checkpoint import load_checkpoint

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
    """`training.policies.ppo:Agent` never unpickles the archive's data entry: a payload planted there does not run."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from core.errors import UserError
    from training.policies.ppo import Agent, agent_spaces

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
