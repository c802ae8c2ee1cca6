"""`activeface-ppo`: train a Stable-Baselines3 PPO agent on ActiveFaceEnv (training/policies/ppo.py flies it live).

    pip install '.[rl]'                                       # stable-baselines3 (optional)
    activeface-ppo --data /tmp/policy-data/policy/latest --timesteps 2048 --out runs/ppo/agent.zip
    ACTIVEFACE_SB3_AGENT=runs/ppo/agent.zip activeface-eval --checkpoint runs/policy/best.pt \\
        --policies stay,oracle,model,training.policies.ppo:Agent --episodes 50

The agent's observation and the evaluator adapter are in training/policies/ppo.py.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass

from core.cli import ArgumentParser, run
from core.errors import ArgumentError, UserError
from core.files import atomic_path
from core.settings import add_options, option, settings_of
from training.policies.ppo import agent_spaces, small


def small_env(data: str, steps: int, seed: int = 0):
    import gymnasium as gym

    from training.env import ActiveFaceEnv

    class Small(gym.ObservationWrapper):
        def __init__(self, env):
            super().__init__(env)
            self.observation_space = agent_spaces()[0]

        def observation(self, obs):
            return small(obs["face"], obs["depth"], obs["detected"])

    return Small(ActiveFaceEnv(data, steps=steps))


@dataclass(frozen=True, kw_only=True)
class PPOSettings:
    data: str = option(help="dataset version whose val humans and objects the agent flies among")
    timesteps: int = option(2048, "environment steps of PPO training")
    steps: int = option(10, "moves per episode")
    seed: int = option(0)
    out: str = option("runs/ppo/agent.zip", "the trained agent (a stable-baselines3 zip)")


SETTINGS = PPOSettings


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-ppo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, PPOSettings)


def execute(args: argparse.Namespace | PPOSettings) -> int:
    args = settings_of(PPOSettings, args)
    if args.timesteps < 64:
        raise ArgumentError(f"--timesteps {args.timesteps}: PPO needs at least one rollout of 64 steps")
    try:
        import torch
        from stable_baselines3 import PPO
    except ImportError as exc:
        raise UserError("stable-baselines3 is an optional extra: pip install '.[rl]'") from exc
    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    env = small_env(args.data, args.steps)
    agent = PPO("MultiInputPolicy", env, n_steps=min(256, args.timesteps), batch_size=64, n_epochs=4, learning_rate=3e-4,
                gamma=0.9, seed=args.seed, device="cpu", verbose=1)
    agent.learn(total_timesteps=args.timesteps)
    with atomic_path(args.out, suffix=".zip") as tmp:  # SB3 adds .zip to a path without it
        agent.save(tmp)
    env.close()
    print(f"saved {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
