"""A Stable-Baselines3 PPO agent's view of ActiveFaceEnv, and the adapter that lets `activeface-eval` fly a saved one.

    ACTIVEFACE_SB3_AGENT=runs/ppo/agent.zip activeface-eval --checkpoint runs/policy/best.pt \\
        --policies stay,oracle,model,training.policies.ppo:Agent --episodes 50

The agent sees what the HydraNet sees, made small for an MLP-free CNN: the face crop at
80x64 (uint8, an "image" to SB3) and the depth crop at 20x16 (metres / 4, clipped to
[0, 1]), plus the detected flag. `Agent` applies the same transform to the evaluator's
crops (a lost face: zeros and detected 0) and acts deterministically. `activeface-ppo`
(training/sb3.py) trains one.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from core.errors import UserError
from schemas.samples import decode_depth, decode_face
from training.policies.moves import MOVES

FACE_SIZE, DEPTH_SIZE, DEPTH_MAX_MM = (80, 64), (20, 16), 4000.0  # (H, W)
AGENT_ENV = "ACTIVEFACE_SB3_AGENT"


def small(face: np.ndarray, depth: np.ndarray, detected: int) -> dict:
    """The agent's observation from full-size crops."""
    import cv2

    return {"face": cv2.resize(face, FACE_SIZE[::-1], interpolation=cv2.INTER_AREA),
            "depth": np.clip(cv2.resize(depth.astype(np.float32), DEPTH_SIZE[::-1], interpolation=cv2.INTER_AREA) / DEPTH_MAX_MM,
                             0, 1).astype(np.float32),
            "detected": np.array([detected], np.float32)}


def agent_spaces():
    """(observation space, action space) the agent is trained and flown with (`small_env`)."""
    from gymnasium import spaces

    observation = spaces.Dict({"face": spaces.Box(0, 255, (*FACE_SIZE, 3), np.uint8),
                               "depth": spaces.Box(0.0, 1.0, DEPTH_SIZE, np.float32),
                               "detected": spaces.Box(0.0, 1.0, (1,), np.float32)})
    return observation, spaces.Discrete(len(MOVES))


class Agent:
    """A saved PPO agent (path in $ACTIVEFACE_SB3_AGENT) as an evaluator policy: `decide(context)`.

    Only the policy weights are read (`policy.pth`, tensors only): the archive's `data` entry,
    which SB3 unpickles with cloudpickle in `PPO.load`, is never deserialised, so a shared
    agent.zip cannot run code here."""

    name = "ppo"

    def __init__(self, path: str | None = None):
        try:
            from gymnasium import spaces
            from stable_baselines3.common.policies import MultiInputActorCriticPolicy
            from stable_baselines3.common.save_util import load_from_zip_file
        except ImportError as exc:
            raise UserError("stable-baselines3 is an optional extra: pip install '.[rl]'") from exc

        path = path or os.environ.get(AGENT_ENV)
        if not path or not Path(path).is_file():
            raise UserError(f"Agent needs a saved PPO agent: set {AGENT_ENV}=<agent.zip> (train one with activeface-ppo)")
        try:
            _, params, _ = load_from_zip_file(path, load_data=False, device="cpu")  # torch.load(weights_only=True) per .pth
        except Exception as exc:  # not a zip, a damaged entry, or objects the weights-only loader refuses
            raise UserError(f"{path}: not a loadable PPO agent of activeface-ppo ({type(exc).__name__}: "
                            f"{str(exc).splitlines()[0][:120] if str(exc) else ''}); train one with activeface-ppo") from exc
        observation, action = agent_spaces()
        # SB3 trains on channel-first images (VecTransposeImage); predict() transposes the HWC crops back
        observation = spaces.Dict({**observation.spaces, "face": spaces.Box(0, 255, (3, *FACE_SIZE), np.uint8)})
        self.policy = MultiInputActorCriticPolicy(observation, action, lambda _: 0.0)
        try:
            self.policy.load_state_dict(params["policy"])
        except (KeyError, RuntimeError, TypeError, AttributeError) as exc:
            raise UserError(f"{path}: its policy weights do not fit the activeface-ppo agent; train one with activeface-ppo") from exc
        self.policy.set_training_mode(False)

    def decide(self, ctx) -> tuple[int, int]:
        if ctx.crops is None:
            obs = small(np.zeros((*FACE_SIZE, 3), np.uint8), np.zeros(DEPTH_SIZE, np.uint16), 0)
        else:
            obs = small(decode_face(ctx.crops[0]), decode_depth(ctx.crops[1]), 1)
        action, _ = self.policy.predict(obs, deterministic=True)
        return MOVES[int(action)]
