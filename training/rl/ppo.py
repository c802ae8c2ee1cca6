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
best is kept (<out>/agent.zip). Interrupted, it resumes from the last selection (ppo-state.json, ppo-state.zip: weights and
optimiser read back without unpickling). Then it is replayed on the val grids (training.trial.replay.ReplayBench).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from core.errors import UserError
from core.seeds import RL_HOLDOUT
from training.rl.settings import PPOGridSettings, RLError
from training.rl.shared import check_resumed, held_out_rows, replay_record

SELECTION_WALKS = 2048  # held-out starts each selection walks
STATE_FILE, STATE_AGENT = "ppo-state.json", "ppo-state.zip"  # what an interrupted run resumes from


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


def held_out_split(data: str, holdout: int, seed: int, border: int) -> tuple[np.ndarray, np.ndarray]:
    """(fit grid rows, held-out grid rows) of the train split: the same seeded draw as the other RL trainers."""
    from training.rl.grid_env import DEFAULT_SIZE, grid_world

    return held_out_rows(len(grid_world(str(data), "train", DEFAULT_SIZE, border).grids.scene_ids), holdout, seed)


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
    from training.trial.settings import TrialArgs

    torch.set_num_threads(settings.threads)
    clock = time.perf_counter()
    version = open_version(settings.data)
    fit, held = held_out_split(settings.data, settings.holdout, settings.seed, settings.border)
    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    train = GridVectorEnv(settings.data, settings.envs, split="train", steps=settings.steps, start="interior", scenes=fit,
                          border=settings.border)
    starts = train.walks.world.starts["interior"]
    held_starts = starts[np.isin(starts[:, 0], held)]
    if len(held_starts) > SELECTION_WALKS:  # a seeded draw of them: selection every few rollouts stays cheap
        held_starts = held_starts[np.sort(np.random.default_rng([settings.seed, RL_HOLDOUT]).permutation(len(held_starts))[:SELECTION_WALKS])]
    evaluation = GridVectorEnv(settings.data, len(held_starts), split="train", steps=settings.steps, start="interior", scenes=held,
                               border=settings.border)
    start_score = float(train.walks.world.grids.score[tuple(held_starts.T)].mean())
    vec = SB3GridVecEnv(train)
    vec.seed(settings.seed)
    agent = PPO("MultiInputPolicy", vec, n_steps=settings.steps, batch_size=settings.batch_size, n_epochs=settings.epochs,
                learning_rate=settings.lr, gamma=1.0, gae_lambda=0.95, ent_coef=settings.entropy, seed=settings.seed, device="cpu",
                policy_kwargs={"features_extractor_class": extractor_class(), "normalize_images": False}, verbose=0)
    state = out / STATE_FILE
    if state.is_file():  # resume: the weights and optimiser of the last selection, its curve and counters
        saved = json.loads(state.read_text())
        check_resumed(saved.get("settings"), settings, state)
        agent.set_parameters(str(out / STATE_AGENT), exact_match=True, device="cpu")  # weights only, as GridAgent reads them
        agent.num_timesteps, curve, best, done = saved["env_steps"], saved["curve"], saved["best"], saved["rollouts"]
        print(f"resumed at rollout {done} ({agent.num_timesteps} env steps) from {state}", flush=True)
    else:
        curve = [{"update": 0, "env_steps": 0, "held_out_gain": float(fly(evaluation, agent_actor(agent), held_starts).mean() - start_score)}]
        best, done = {"update": 0, "gain": curve[0]["held_out_gain"]}, 0
        agent.save(out / "agent.zip")
    prepared = round(time.perf_counter() - clock, 1)

    class Selection(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rollouts = done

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
            agent.save(out / STATE_AGENT)
            write_text_atomic(state, json_text({"settings": asdict(settings), "env_steps": int(self.num_timesteps), "curve": curve,
                                                "best": best, "rollouts": self.rollouts}))
            print(f"rollout {self.rollouts} ({self.num_timesteps} env steps): held-out train gain {100 * gain:+.2f} "
                  f"(best {100 * best['gain']:+.2f} at {best['update']})", flush=True)

    started = time.perf_counter()
    left = settings.timesteps - agent.num_timesteps
    if left > 0:
        agent.learn(total_timesteps=left, callback=Selection(), progress_bar=not settings.no_progress, reset_num_timesteps=False)
    trained = round(time.perf_counter() - started, 1)
    chosen = GridAgent(str(out / "agent.zip"), settings.steps)
    record = replay_record("ppo", settings, version, TrialArgs(), lambda val: ActorReplay(settings.data, "val", chosen), best, curve,
                           clock, "PPO from scratch on the train grids", prepare_seconds=prepared, train_seconds=trained,
                           env_steps_per_second=round(settings.timesteps / max(trained, 1e-9), 1))
    state.unlink(missing_ok=True)
    (out / STATE_AGENT).unlink(missing_ok=True)
    return record


AGENT_ENV = "ACTIVEFACE_GRID_AGENT"


class GridAgent:
    """A saved `activeface-rl ppo` agent, its policy weights only (the archive's pickled `data` is never read, so a
    shared agent.zip cannot run code): deterministic actions on batched grid-env observations."""

    def __init__(self, path: str, steps: int = 10, size: tuple[int, int] | None = None):
        sb3()
        from stable_baselines3.common.policies import MultiInputActorCriticPolicy
        from stable_baselines3.common.save_util import load_from_zip_file

        from training.rl.grid_env import DEFAULT_SIZE, observation_space

        if not Path(path).is_file():
            raise RLError(f"{path}: no agent there; train one with `activeface-rl ppo`")
        try:
            _, params, _ = load_from_zip_file(path, load_data=False, device="cpu")  # torch.load(weights_only=True) per .pth
        except Exception as exc:  # not a zip, a damaged entry, or objects the weights-only loader refuses
            raise RLError(f"{path}: not a loadable agent of `activeface-rl ppo` ({type(exc).__name__}); train one") from exc
        from gymnasium import spaces

        self.size = tuple(size or DEFAULT_SIZE)
        single = observation_space(self.size, steps)
        single = spaces.Dict({**single.spaces, "face": spaces.Box(0, 255, (3, *self.size), np.uint8)})  # SB3 trains channels first
        self.policy = MultiInputActorCriticPolicy(single, spaces.Discrete(9), lambda _: 0.0, features_extractor_class=extractor_class(),
                                                  normalize_images=False)
        try:
            self.policy.load_state_dict(params["policy"])
        except (KeyError, RuntimeError, TypeError, AttributeError) as exc:
            raise RLError(f"{path}: its weights do not fit an `activeface-rl ppo` agent at {self.size}; train one") from exc
        self.policy.set_training_mode(False)

    def __call__(self, obs, info=None, envs=None) -> np.ndarray:
        batch = {k: np.asarray(v) for k, v in obs.items()}
        batch["face"] = batch["face"].transpose(0, 3, 1, 2)
        action, _ = self.policy.predict(batch, deterministic=True)
        return np.asarray(action).reshape(-1)


class GridAgentPolicy:
    """The agent flown live (`activeface-eval --policies training.rl.ppo:GridAgentPolicy`, agent path in
    $ACTIVEFACE_GRID_AGENT): the live crops made into the grid env's observation (resized as the crop cache does, depth
    in its 16 mm steps), the features, the moves left and the `avoid` mask. A lost face without a projected crop: zeros."""

    name = "ppo-grid"

    def __init__(self, path: str | None = None):
        import os

        path = path or os.environ.get(AGENT_ENV)
        if not path:
            raise RLError(f"GridAgentPolicy needs an agent: set {AGENT_ENV}=<agent.zip> (train one with `activeface-rl ppo`)")
        self.agent = GridAgent(path)

    def decide(self, ctx) -> tuple[int, int]:
        from labelers.plan import MOVES
        from schemas.samples import decode_depth, decode_face
        from training.crops.reader import fit_crops
        from training.rl.grid_env import cache_depth_mm
        from training.trial.cache import FEATURES, depth_to_u8

        crops = ctx.crops or ctx.projected
        height, width = self.agent.size
        if crops is None:
            face, depth = np.zeros((height, width, 3), np.uint8), np.zeros((height, width), np.uint16)
        else:
            face, depth = fit_crops(decode_face(crops[0]), decode_depth(crops[1]), self.agent.size)
            depth = cache_depth_mm(depth_to_u8(depth))
        features = np.zeros(len(FEATURES), np.float32) if ctx.features is None else np.asarray(ctx.features, np.float32)
        avoid = np.array([tuple(m) in ctx.avoid for m in MOVES.tolist()], np.int8)
        obs = {"face": face[None], "depth": depth[None], "detected": np.array([int(ctx.crops is not None)]), "features": features[None],
               "left": np.array([min(int(ctx.left or 10), 10)]), "avoid": avoid[None]}
        dh, dv = MOVES[int(self.agent(obs)[0])]
        return int(dh), int(dv)
