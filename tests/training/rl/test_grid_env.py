"""ActiveFaceGrid-v0: the recorded grids as an env that walks exactly as replay does, batched, checked, and fast."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from labelers.plan import MOVES


def test_the_exact_expected_return_of_a_deterministic_policy_is_replay_s_final_score():
    from training.offline.walks import NO_DECISION, Grids, TablePolicy, walk
    from training.rl.expected import expected_final, one_hot_moves
    from training.trial.replay import LeftTablePolicy

    rng = np.random.default_rng(0)
    shape, steps = (4, 9, 8), 10
    detected = rng.random(shape) < 0.6
    score = np.where(detected, rng.random(shape), 0.0)
    grids = Grids(np.arange(shape[0]), score, detected, detected, np.where(detected, "k", "").astype(object), 0, "val")
    moves = rng.integers(0, 9, (steps + 1, *shape))
    tables = [TablePolicy(*(np.where(detected, MOVES[m][..., axis], NO_DECISION).astype(np.int8) for axis in (0, 1))) for m in moves]
    start = np.argwhere(detected)
    value = expected_final(torch.tensor(score), torch.tensor(detected), one_hot_moves(moves), steps)
    for k in (1, 2, 5, steps):  # a lost face is undone; a lost face on the last move scores 0
        final = walk(grids, start, LeftTablePolicy(tables), k)["score"][:, -1]
        assert np.array_equal(value[k].numpy()[tuple(start.T)], final)
    # a stochastic policy's value is the mean of its deterministic ones, weighted: mixing two tables half and half at k = 1
    half = 0.5 * one_hot_moves(moves) + 0.5 * one_hot_moves(np.zeros_like(moves))
    mixed = expected_final(torch.tensor(score), torch.tensor(detected), half, 1)[1]
    stay = expected_final(torch.tensor(score), torch.tensor(detected), one_hot_moves(np.zeros_like(moves)), 1)[1]
    assert torch.allclose(mixed, 0.5 * value[1] + 0.5 * stay)


def test_the_grid_env_passes_gymnasium_s_checker_and_make_vec_gives_the_batched_env(rl_cache):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import training.env  # noqa: F401  (registers the ids)
    from training.rl.grid_env import GridVectorEnv

    version = str(rl_cache[0])
    for actions in ("discrete", "multi"):
        env = gym.make("ActiveFaceGrid-v0", data=version, actions=actions, border=1)
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs) and info["detected"] and obs["left"] == 10
        assert set(obs) == {"face", "depth", "detected", "features", "left", "avoid"}  # ActiveFace-v0's keys
    envs = gym.make_vec("ActiveFaceGrid-v0", num_envs=16, vectorization_mode="vector_entry_point", data=version, border=1)
    assert isinstance(envs, GridVectorEnv)
    obs, _ = envs.reset(seed=0)
    assert obs["face"].shape == (16, 48, 40, 3) and obs["face"].dtype == np.uint8 and obs["depth"].dtype == np.uint16
    assert envs.observation_space.contains(obs)
    again, _ = envs.reset(seed=0)
    assert np.array_equal(obs["face"], again["face"])  # seeded: the same starts
    for step in range(10):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert not terminated.any() and truncated.all() == (step == 9)
    assert "final_obs" in info and info["final_obs"]["left"].tolist() == [0] * 16 and obs["left"].tolist() == [10] * 16


def test_a_move_off_the_grid_is_blocked_and_a_lost_face_is_remembered(rl_cache):
    from training.rl.grid_env import ActiveFaceGridEnv

    env = ActiveFaceGridEnv(str(rl_cache[0]), border=1)
    world = env.walks.world
    rows, cols = world.grids.shape[1:]
    env.reset(options={"start": (0, 0, 0)})
    obs, _, _, _, info = env.step(MOVES.tolist().index([-1, -1]))  # up and left from the corner: blocked on both axes
    assert (info["gy"], info["gx"]) == (0, 0) and info["moved"].tolist() == [0, 0]
    lost = np.argwhere(~world.grids.detected[0])
    if len(lost):
        gy, gx = lost[0]
        ny, nx = (gy, gx + 1) if gx + 1 < cols else (gy, gx - 1)
        env.reset(options={"start": (0, ny, nx)})
        obs, reward, _, _, info = env.step(MOVES.tolist().index([gx - nx, 0]))
        assert not info["detected"] and info["true_score"] == 0 and obs["detected"] == 0
        obs, _, _, _, _ = env.step(MOVES.tolist().index([nx - gx, 0]))
        assert obs["avoid"][MOVES.tolist().index([gx - nx, 0])] == 1  # the move back onto the lost cell is flagged
    with pytest.raises(Exception, match="not in"):
        env.step(9)
    with pytest.raises(Exception, match="choose one of"):
        ActiveFaceGridEnv(str(rl_cache[0]), split="test")


@pytest.mark.parametrize("which", ["center", "interior"])
def test_every_baseline_and_a_trial_net_get_the_same_final_score_in_the_grid_env_as_in_replay(rl_cache, which):
    from schemas.info import open_version
    from training.offline.walks import GridOracle, StayReplay, walk
    from training.rl.fly import ActorReplay, fly, grid_policy
    from training.rl.grid_env import GridVectorEnv
    from training.trial.fit import SplitData, policy_on
    from training.trial.net import load_trial
    from training.trial.replay import table_policy
    from training.trial.settings import TrialSettings

    version, checkpoint, _ = rl_cache
    net, inputs, _ = load_trial(checkpoint)
    val = SplitData(open_version(version), "val", net.args, 10, 0, False, border=1)
    envs = GridVectorEnv(str(version), 1, border=1)
    start = envs.walks.world.starts[which]
    envs = GridVectorEnv(str(version), len(start), border=1)
    replay = {"stay": StayReplay(), "grid-oracle": GridOracle(),
              "parallax": table_policy(val, np.where(val.detected[:, None], val.cache.parallax, -128), val.detected),
              f"trial:{checkpoint}": policy_on(net, inputs, val, TrialSettings(data=str(version), out="x", args=net.args))}
    for name, policy in replay.items():
        want = walk(val.grids, start, policy, 10)["score"][:, -1]
        assert np.array_equal(fly(envs, grid_policy(name), start), want), name
        # and the grid env's actor as a replay policy walks the same
        assert np.array_equal(walk(val.grids, start, ActorReplay(str(version), "val", grid_policy(name), border=1), 10)["score"][:, -1], want)


def test_the_sb3_adapter_trains_ppo_on_the_grid_walks(rl_cache, tmp_path):
    from stable_baselines3 import PPO

    from training.rl.grid_env import GridVectorEnv
    from training.rl.ppo import SB3GridVecEnv, extractor_class

    vec = SB3GridVecEnv(GridVectorEnv(str(rl_cache[0]), 8, split="train", border=1, steps=3))
    vec.seed(0)
    obs = vec.reset()
    assert obs["face"].shape == (8, 48, 40, 3)
    vec.step_async(np.zeros(8, np.int64))
    obs, reward, done, infos = vec.step_wait()
    assert not done.any() and reward.dtype == np.float32
    for _ in range(2):
        obs, reward, done, infos = vec.step(np.zeros(8, np.int64))
    assert done.all() and infos[0]["terminal_observation"]["left"] == 0 and not infos[0]["TimeLimit.truncated"]
    agent = PPO("MultiInputPolicy", vec, n_steps=3, batch_size=8, n_epochs=1, gamma=1.0, seed=0, device="cpu",
                policy_kwargs={"features_extractor_class": extractor_class(), "features_extractor_kwargs": {"width": 4},
                               "normalize_images": False})
    agent.learn(total_timesteps=48)
    action, _ = agent.predict(obs, deterministic=True)
    assert action.shape == (8,) and ((0 <= action) & (action < 9)).all()
    # saved, it is read back from its weights alone (the pickled part of the zip is never opened) and acts the same
    from training.rl.ppo import GridAgent

    agent.save(tmp_path / "agent.zip")
    with pytest.raises(Exception, match="do not fit"):
        GridAgent(str(tmp_path / "agent.zip"), steps=3)  # built at width 32: the saved agent's width 4 does not fit
    import training.rl.ppo as ppo

    original = ppo.extractor_class
    try:
        ppo.extractor_class = lambda: _width(original(), 4)
        reread = GridAgent(str(tmp_path / "agent.zip"), steps=3)
    finally:
        ppo.extractor_class = original
    assert np.array_equal(reread(obs), action)


def _width(cls, width):
    class Narrow(cls):
        def __init__(self, observation_space, width=width):
            super().__init__(observation_space, width)

    return Narrow
