"""The Gymnasium env refuses bad arguments, actions and steps with one message."""

from __future__ import annotations

import pytest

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
