"""PPO from scratch on the recorded grids (Stable-Baselines3), the trial net's CNN as its feature extractor.

    from training.rl.ppo import PPOGridSettings, run_ppo, SB3GridVecEnv
    record = run_ppo(PPOGridSettings(data="/data/policy/latest", out="runs/rl/ppo", timesteps=1_000_000))
    vec = SB3GridVecEnv(GridVectorEnv(data, num_envs=256, split="train"))   # any SB3 algorithm on the grid walks

The agent reads the grid env's whole observation (training/rl/grid_env.py): the RGB-D crop through the trial net's
conv body (random weights: from scratch), then the face pipeline's outputs, the moves left, the `avoid` mask and the
detected flag. Rewards are the change of true-identity score with gamma 1, so a walk's return is its final score
less its start's. Train walks start at the detected interior cells of the train scenes less `holdout` held-out ones;
every `eval_every` rollouts the deterministic agent walks the held-out scenes' detected interior starts (a seeded draw
of SELECTION_WALKS of them) and the
best is kept (<out>/agent.zip). Then it is replayed on the val grids (training.trial.replay.ReplayBench).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from core.errors import UserError
from core.seeds import RL_HOLDOUT
from training.rl.finetune import write_curve
from training.rl.settings import PPOGridSettings, RLError

SELECTION_WALKS = 2048  # held-out starts each selection walks


def sb3():
    try:
        import stable_baselines3
    except ImportError as exc:
        raise UserError("stable-baselines3 is an optional extra: pip install '.[rl]'") from exc
    return stable_baselines3


def adapter_class():
    from stable_baselines3.common.vec_env import VecEnv

    class SB3GridVecEnv(VecEnv):
        """GridVectorEnv as an SB3 VecEnv: every walk ends together, as an episode's end (done, not a time-limit
        truncation: the observation's `left` makes the end part of the state); each walk's last view is its
        terminal_observation."""

        def __init__(self, envs):
            self.envs = envs
            super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
            self._actions = None

        def reset(self):
            seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
            obs, _ = self.envs.reset(seed=seed)
            self._reset_seeds()
            return obs

        def step_async(self, actions):
            self._actions = np.asarray(actions)

        def step_wait(self):
            obs, reward, terminated, truncated, info = self.envs.step(self._actions)
            done = terminated | truncated
            infos = [{} for _ in range(self.num_envs)]
            if done.any():
                final = info["final_obs"]
                for i in np.flatnonzero(done):
                    # a walk's end is its end (`left` says it is coming): no value to bootstrap past it
                    infos[i] = {"terminal_observation": {k: v[i] for k, v in final.items()}, "TimeLimit.truncated": False}
            return obs, reward.astype(np.float32), done, infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.envs, attr_name)] * len(self._indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self.envs, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [getattr(self.envs, method_name)(*args, **kwargs)] * len(self._indices(indices))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._indices(indices))

        def _indices(self, indices):
            if indices is None:
                return range(self.num_envs)
            return [indices] if isinstance(indices, int) else indices

    return SB3GridVecEnv


def SB3GridVecEnv(envs):  # noqa: N802  (a class made on first use, so that SB3 stays optional)
    return adapter_class()(envs)


def extractor_class():
    import torch
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from torch import nn

    from training.crops.reader import DEPTH_MAX_MM
    from training.trial.net import _block

    class CropExtractor(BaseFeaturesExtractor):
        """The trial net's conv body (4 blocks, a 3x3 pooled map) over the RGB-D crop, then the other observations."""

        def __init__(self, observation_space, width: int = 32):
            extra = sum(int(np.prod(observation_space[k].shape)) if k != "left" and k != "detected" else int(observation_space[k].n)
                        for k in ("features", "left", "avoid", "detected"))
            super().__init__(observation_space, 4 * width * 9 + extra)
            w = width
            self.body = nn.Sequential(*_block(4, w, 2), *_block(w, 2 * w, 2), *_block(2 * w, 3 * w, 2), *_block(3 * w, 4 * w, 1),
                                      nn.AdaptiveAvgPool2d(3), nn.Flatten())

        def forward(self, obs):
            face = obs["face"]
            if face.shape[-1] == 3:  # (B, H, W, 3), as the env gives it; SB3 may have moved the channels first already
                face = face.permute(0, 3, 1, 2)
            planes = torch.cat([face / 64.0 - 2.0, (obs["depth"] / DEPTH_MAX_MM).clamp(0, 1)[:, None]], 1)
            rest = [obs[k].flatten(1) for k in ("features", "left", "avoid", "detected")]  # the buffer keeps Discrete as (B, 1, n)
            return torch.cat([self.body(planes), *rest], 1)

    return CropExtractor


def held_out_split(data: str, holdout: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(fit grid rows, held-out grid rows) of the train split: the same seeded draw as the other RL trainers."""
    from training.rl.grid_env import DEFAULT_BORDER, DEFAULT_SIZE, grid_world

    scenes = len(grid_world(str(data), "train", DEFAULT_SIZE, DEFAULT_BORDER).grids.scene_ids)
    if holdout >= scenes:
        raise RLError(f"--holdout {holdout} leaves nothing to train on: the train split has {scenes} scenes")
    order = np.random.default_rng([seed, RL_HOLDOUT]).permutation(scenes)
    return np.sort(order[holdout:]), np.sort(order[:holdout])


def agent_actor(agent):
    """A grid-env actor (training.rl.fly) of an SB3 agent: its deterministic action per walk."""
    return lambda obs, info, envs: np.asarray(agent.predict(obs, deterministic=True)[0]).reshape(-1)


def run_ppo(settings: PPOGridSettings) -> dict:
    sb3()
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from core.files import json_text, write_text_atomic
    from schemas.info import open_version
    from training.rl.fly import ActorReplay, fly
    from training.rl.grid_env import GridVectorEnv
    from training.trial.fit import SplitData
    from training.trial.replay import REPLAY_BORDER, ReplayBench
    from training.trial.settings import TrialArgs

    torch.set_num_threads(settings.threads)
    clock = time.perf_counter()
    version = open_version(settings.data)
    fit, held = held_out_split(settings.data, settings.holdout, settings.seed)
    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    train = GridVectorEnv(settings.data, settings.envs, split="train", steps=settings.steps, start="interior", scenes=fit)
    starts = train.walks.world.starts["interior"]
    held_starts = starts[np.isin(starts[:, 0], held)]
    if len(held_starts) > SELECTION_WALKS:  # a seeded draw of them: selection every few rollouts stays cheap
        held_starts = held_starts[np.sort(np.random.default_rng([settings.seed, RL_HOLDOUT]).permutation(len(held_starts))[:SELECTION_WALKS])]
    evaluation = GridVectorEnv(settings.data, len(held_starts), split="train", steps=settings.steps, start="interior", scenes=held)
    start_score = float(train.walks.world.grids.score[tuple(held_starts.T)].mean())
    vec = SB3GridVecEnv(train)
    vec.seed(settings.seed)
    agent = PPO("MultiInputPolicy", vec, n_steps=settings.steps, batch_size=settings.batch_size, n_epochs=settings.epochs,
                learning_rate=settings.lr, gamma=1.0, gae_lambda=0.95, ent_coef=settings.entropy, seed=settings.seed, device="cpu",
                policy_kwargs={"features_extractor_class": extractor_class(), "normalize_images": False}, verbose=0)
    curve = [{"update": 0, "env_steps": 0, "held_out_gain": float(fly(evaluation, agent_actor(agent), held_starts).mean() - start_score)}]
    best = {"update": 0, "gain": curve[0]["held_out_gain"]}
    agent.save(out / "agent.zip")
    prepared = round(time.perf_counter() - clock, 1)

    class Selection(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rollouts = 0

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.rollouts += 1
            if self.rollouts % settings.eval_every:
                return
            gain = float(fly(evaluation, agent_actor(agent), held_starts).mean() - start_score)
            curve.append({"update": self.rollouts, "env_steps": int(self.num_timesteps), "held_out_gain": gain})
            if gain > best["gain"]:
                best.update(update=self.rollouts, gain=gain)
                agent.save(out / "agent.zip")
            print(f"rollout {self.rollouts} ({self.num_timesteps} env steps): held-out train gain {100 * gain:+.2f} "
                  f"(best {100 * best['gain']:+.2f} at {best['update']})", flush=True)

    started = time.perf_counter()
    agent.learn(total_timesteps=settings.timesteps, callback=Selection(), progress_bar=not settings.no_progress)
    trained = round(time.perf_counter() - started, 1)
    agent = PPO.load(out / "agent.zip", device="cpu")
    val = SplitData(version, "val", TrialArgs(), settings.steps, 2, not settings.no_progress, REPLAY_BORDER)
    bench = ReplayBench(val, settings.steps)
    replayed = bench.score(ActorReplay(settings.data, "val", agent_actor(agent)))
    print(bench.line(best["update"], replayed), flush=True)
    record = {"method": "ppo", "settings": asdict(settings), "dataset": version.info.version, "data": str(version.path),
              "prepare_seconds": prepared, "train_seconds": trained, "seconds": round(time.perf_counter() - clock, 1),
              "env_steps_per_second": round(settings.timesteps / max(trained, 1e-9), 1), "selected": best, "curve": curve,
              "baselines": bench.baselines, "replay": replayed}
    write_text_atomic(out / "ppo.json", json_text(record))
    write_curve(out, curve, "PPO from scratch on the train grids")
    return record
