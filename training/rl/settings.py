"""What the RL trainers are told, as typed values (their flags are made from these fields, core.settings), and what
they refuse. Imports no torch: `activeface-rl --help` answers at once.

    from training.rl.settings import MemorySettings
    settings = MemorySettings(data="/data/policy/latest", checkpoint="runs/policy/trial.pt", out="runs/rl/memory")
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.errors import UserError
from core.settings import option


class RLError(UserError, ValueError):
    """An RL run was asked for wrongly or its inputs cannot serve it (the message says which and the fix)."""


def check_integers(checks) -> None:
    """checks: (flag, value, low, high) rows; RLError for the first value that is not an integer in [low, high]."""
    for flag, value, low, high in checks:
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise RLError(f"{flag} {value!r} is out of range; must be an integer between {low} and {high}")


def check_rates(checks) -> None:
    """checks: (flag, value) rows; RLError for the first value that is not a finite number >= 0."""
    for flag, value in checks:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise RLError(f"{flag} {value!r} must be a finite number >= 0")


@dataclass(frozen=True, kw_only=True)
class FromImitation:
    """The settings of a trainer that starts from the imitation net (finetune, memory): its own follow these."""

    data: str = option(help='dataset version folder (its train grids are trained on, its val grids replayed)')
    checkpoint: str = option(help='the imitation net to start from: a trial.pt of `make policy` or `activeface-trial --target move`')
    out: str = option(help='output folder')
    holdout: int = option(60, 'train scenes held out (a seeded draw) to select on')
    eval_every: int = option(50, 'updates between selections on the held-out scenes')
    steps: int = option(10, 'moves per walk')
    border: int = option(3, 'walks start on detected cells at least this far from every edge (replay: 3)')
    seed: int = option(0, 'seed of the held-out draw, the walks and the weights')
    threads: int = option(2, 'torch threads')
    workers: int = option(2, 'processes building the crop cache, if it is missing')
    no_progress: bool = option(False, "no progress bars")

    def check(self, integers, rates) -> None:
        """The shared fields' ranges, then the trainer's own (flag, value, low, high) and (flag, value) rows."""
        check_integers(tuple(integers) + (("--holdout", self.holdout, 1, 10**5), ("--eval-every", self.eval_every, 1, 10**6),
                                          ("--steps", self.steps, 1, 50), ("--border", self.border, 0, 100),
                                          ("--seed", self.seed, 0, 2**63 - 1), ("--threads", self.threads, 1, 256),
                                          ("--workers", self.workers, 0, 64)))
        check_rates(rates)


@dataclass(frozen=True, kw_only=True)
class FinetuneSettings(FromImitation):
    updates: int = option(600, 'gradient updates')
    scenes: int = option(32, 'train scenes per update')
    lr: float = option(2e-3, 'Adam learning rate')
    kl: float = option(0.005, 'weight of the KL divergence from the imitation policy')

    def __post_init__(self):
        self.check((("--updates", self.updates, 1, 10**6), ("--scenes", self.scenes, 1, 10**5)), (("--lr", self.lr), ("--kl", self.kl)))
        if not 0 < self.lr <= 1:
            raise RLError(f"--lr {self.lr!r} must be in (0, 1]")


@dataclass(frozen=True, kw_only=True)
class MemorySettings(FromImitation):
    updates: int = option(1500, 'policy-gradient updates')
    starts: int = option(512, 'walk starts per update')
    group: int = option(4, 'walks per start (the leave-one-out baseline)')
    lr: float = option(1e-3, 'Adam learning rate')
    kl: float = option(0.01, 'weight of the KL divergence from the imitation policy')

    def __post_init__(self):
        self.check((("--updates", self.updates, 1, 10**6), ("--starts", self.starts, 1, 10**6), ("--group", self.group, 2, 64)),
                   (("--lr", self.lr), ("--kl", self.kl)))


@dataclass(frozen=True, kw_only=True)
class PPOGridSettings:
    data: str = option(help='dataset version folder (its train grids are trained on, its val grids replayed)')
    out: str = option(help='output folder')
    timesteps: int = option(1_000_000, 'env steps of PPO training')
    envs: int = option(256, 'walks stepped together')
    lr: float = option(3e-4, 'learning rate')
    batch_size: int = option(512, 'PPO minibatch')
    epochs: int = option(4, 'PPO epochs per rollout')
    entropy: float = option(0.01, 'entropy bonus')
    holdout: int = option(60, 'train scenes held out (a seeded draw) to select on')
    eval_every: int = option(20, 'rollouts between selections on the held-out scenes')
    steps: int = option(10, 'moves per walk')
    border: int = option(3, 'walks start on detected cells at least this far from every edge (replay: 3)')
    seed: int = option(0, 'seed of the held-out draw, the walks and the weights')
    threads: int = option(2, 'torch threads')
    no_progress: bool = option(False, "no progress bars")

    def __post_init__(self):
        check_integers((("--timesteps", self.timesteps, 1, 10**10), ("--envs", self.envs, 1, 1 << 16),
                                       ("--batch-size", self.batch_size, 8, 1 << 16), ("--epochs", self.epochs, 1, 100),
                                       ("--holdout", self.holdout, 1, 10**5), ("--eval-every", self.eval_every, 1, 10**6),
                                       ("--steps", self.steps, 1, 50), ("--border", self.border, 0, 100), ("--seed", self.seed, 0, 2**32 - 1),
                                       ("--threads", self.threads, 1, 256)))
        if self.timesteps < self.envs * self.steps:
            raise RLError(f"--timesteps {self.timesteps}: PPO needs at least one rollout of --envs x --steps = {self.envs * self.steps} moves")
        check_rates((("--lr", self.lr), ("--entropy", self.entropy)))
