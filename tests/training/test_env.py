"""ActiveFaceEnv on the smoke version: the Gymnasium contract, deterministic resets, reward bookkeeping,
vector use, and the evaluator flying a policy of one's own."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from core.errors import ArgumentError
from training import evaluate
from training.env import ENV_ID, ActiveFaceEnv
from training.policies.moves import MOVES

pytestmark = pytest.mark.slow


class AlwaysRight:
    """A policy of one's own, for `activeface-eval --policies tests.training.test_env:AlwaysRight`."""

    def decide(self, ctx):
        return 1, 0


@pytest.fixture(scope="module")
def data(smoke_run):
    return str(smoke_run[1])


@pytest.fixture(scope="module")
def env(data):
    made = gym.make(f"training.env:{ENV_ID}", data=data, steps=3, render_mode="rgb_array")
    yield made
    made.close()


def test_the_environment_passes_gymnasium_s_checker_and_renders_the_camera_frame(env):
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (480, 640, 3) and frame.std() > 0


def test_annotated_frames_carry_their_banners_and_make_a_video(env, tmp_path):
    import av

    from core.video import write_mp4

    env.reset(seed=0)
    env.step(2)  # MOVES[2] = (1, 0): right
    raw = env.render()
    env.unwrapped.annotate = True
    try:
        drawn = env.render()
    finally:
        env.unwrapped.annotate = False
    band = raw.shape[0] // 14
    assert np.array_equal(drawn[band:-band], raw[band:-band]) and not np.array_equal(drawn[-band:], raw[-band:])
    with av.open(str(write_mp4([raw, drawn], tmp_path / "e.mp4"))) as container:
        assert sum(1 for _ in container.decode(video=0)) == 2


def test_reset_with_a_seed_is_deterministic_across_instances(env, data):
    other = ActiveFaceEnv(data, steps=3)
    try:
        for seed in (0, 5):
            (a, info_a), (b, info_b) = env.reset(seed=seed), other.reset(seed=seed)
            assert all(np.array_equal(a[k], b[k]) for k in a) and info_a == info_b
            assert a["detected"] == 1 and info_a["detected"]  # center starts are redrawn until a face shows
        first, _ = env.reset(seed=0)
        second, _ = env.reset(seed=5)
        assert not np.array_equal(first["face"], second["face"])
    finally:
        other.close()


def test_rewards_add_up_to_the_change_in_true_score_and_the_episode_is_truncated_after_steps(env):
    obs, info = env.reset(seed=1)
    start, total, rewards = info["true_score"], 0.0, []
    for step in range(3):
        obs, reward, terminated, truncated, info = env.step(2)  # MOVES[2] = (1, 0): right
        assert env.observation_space.contains(obs) and not terminated and truncated == (step == 2)
        total += reward
        rewards.append(reward)
    assert total == pytest.approx(info["true_score"] - start) and info["offset_h"] > 0 and info["step"] == 3
    assert MOVES[2] == (1, 0)


def test_multi_discrete_actions_and_the_score_reward(data):
    multi = ActiveFaceEnv(data, steps=2, actions="multi", reward="score")
    try:
        _, start = multi.reset(seed=1)
        _, reward, _, _, info = multi.step(np.array([2, 1]))  # (a_h - 1, a_v - 1) = (1, 0)
        assert reward == pytest.approx(info["true_score"]) and info["offset_h"] > start["offset_h"]
        with pytest.raises(ArgumentError, match="action"):
            multi.step(np.array([3, 0]))
    finally:
        multi.close()
    with pytest.raises(ArgumentError, match="reward='points'"):
        ActiveFaceEnv(data, reward="points")


def test_vector_envs_run_one_simulator_per_process(data):
    envs = gym.vector.AsyncVectorEnv([lambda: ActiveFaceEnv(data, steps=2)] * 2, context="spawn")
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs["face"].shape == (2, 160, 128, 3)
        obs, rewards, terminated, truncated, _ = envs.step(np.array([0, 2]))
        assert rewards.shape == (2,) and not terminated.any()
    finally:
        envs.close()


def test_the_evaluator_flies_a_policy_named_by_its_module(data, tmp_path):
    import pyarrow.parquet as pq

    name = "tests.training.test_env:AlwaysRight"
    assert evaluate.main(["--data", data, "--policies", f"stay,{name}", "--episodes", "1", "--steps", "2", "--workers", "1",
                          "--out", str(tmp_path), "--no-progress"]) == 0
    table = pq.read_table(tmp_path / "episodes.parquet").to_pylist()
    mine = [r for r in table if r["policy"] == name]
    assert len(mine) == 3 and mine[-1]["offset_h"] > mine[0]["offset_h"]
    assert evaluate.main(["--data", data, "--policies", "tests.training.test_env:Nothing", "--out", str(tmp_path)]) == 2


def test_two_views_show_the_previous_view_and_the_move(data):
    env = ActiveFaceEnv(data, steps=3, views=2)
    try:
        check_env(env, skip_render_check=True)
        obs, _ = env.reset(seed=2)
        assert obs["previous_detected"] == 0 and obs["last_move"].tolist() == [0, 0]  # the first step has no previous view
        assert np.array_equal(obs["previous_face"], obs["face"])
        first = obs["face"]
        obs, *_ = env.step(MOVES.index((1, -1)))
        assert obs["last_move"].tolist() == [1, -1] and np.array_equal(obs["previous_face"], first)
        assert env.observation_space.contains(obs)
    finally:
        env.close()
    with pytest.raises(ArgumentError, match="views=3"):
        ActiveFaceEnv(data, views=3)
