"""Policies flown on GridVectorEnv, batched: the replay baselines and a trial net, as they act on its observations.

    from training.rl.fly import fly, grid_policy
    envs = GridVectorEnv(data, num_envs=len(starts), split="val")
    final = fly(envs, grid_policy("parallax"), starts)        # (N,) true scores after `steps` moves from each start

Each policy maps (observations, info, envs) to (N,) Discrete(9) actions. Where the face is lost, stay, parallax and
a trial net undo the move that brought the walk there (`info["moved"]`), as replay's table policies do
(training.offline.walks.TablePolicy); `grid-oracle` is privileged: it reads the neighbours' recorded scores.
"""

from __future__ import annotations

import numpy as np

from core.errors import ArgumentError
from labelers.plan import MOVES
from training.rl.grid_env import move_index, undo_moves

GRID_POLICIES = ("stay", "parallax", "grid-oracle")  # and trial:<checkpoint>


def undo(info: dict) -> np.ndarray:
    return undo_moves(np.asarray(info["moved"]))


def stay(obs, info, envs) -> np.ndarray:
    return np.zeros(len(obs["detected"]), np.int64)


def parallax(obs, info, envs) -> np.ndarray:
    return np.where(np.asarray(obs["detected"]) == 1, info["parallax"], undo(info))


def grid_oracle(obs, info, envs) -> np.ndarray:
    """Privileged: replay's GridOracle (the move onto the best recorded neighbour, or stay) at each walk's cell."""
    from training.offline.walks import GridOracle

    walks = envs.walks
    move = GridOracle().moves_for(walks.world.grids, walks.s, walks.y, walks.x, None, None)
    return move_index(move[:, 0], move[:, 1])


class TrialActor:
    """A trial checkpoint acting on batched grid-env observations: its crops (depth back to the cache's uint8 steps),
    features and moves left, as its replay decides; where the face is lost and it was not trained there, undo."""

    def __init__(self, checkpoint: str):
        from training.trial.policy import TrialPolicy

        self.policy = TrialPolicy(checkpoint)
        if self.policy.avoid_lost:
            raise ArgumentError(f"{checkpoint}: a net that remembers lost cells (--avoid-lost) is not flown here yet")

    def __call__(self, obs, info, envs) -> np.ndarray:
        from training.trial.cache import depth_to_u8

        left = np.minimum(np.asarray(obs["left"]), self.policy.planned) if self.policy.net.args.reads_left else None
        moves = self.policy.moves(np.asarray(obs["face"]), depth_to_u8(np.asarray(obs["depth"])), np.asarray(obs["features"]), left)
        acted = move_index(moves[:, 0], moves[:, 1])
        if self.policy.acts_when_lost:
            return acted
        return np.where(np.asarray(obs["detected"]) == 1, acted, undo(info))


def grid_policy(name: str):
    if name.startswith("trial:"):
        return TrialActor(name.partition(":")[2])
    table = {"stay": stay, "parallax": parallax, "grid-oracle": grid_oracle}
    if name not in table:
        raise ArgumentError(f"unknown grid policy {name!r}; choose from {', '.join(GRID_POLICIES)} or trial:<checkpoint>")
    return table[name]


def fly(envs, policy, starts: np.ndarray) -> np.ndarray:
    """(N,) true-identity scores after `envs.steps` moves of `policy` from each start (N = envs.num_envs)."""
    obs, info = envs.reset(options={"starts": starts})
    for _ in range(envs.steps):
        obs, _, _, truncated, info = envs.step(policy(obs, info, envs))
    return np.asarray(info["final_info"]["true_score"])


class ActorReplay:
    """A grid-env actor as a replay policy (training.offline.walks.walk's moves_at), so that ReplayBench and
    activeface-replay score it with their starts and paired intervals: each step it is shown the grid env's
    observation and info of every walk's cell, built from the same GridWorld."""

    def __init__(self, data: str, split: str, actor, size=None, border: int | None = None):
        from training.rl.grid_env import DEFAULT_BORDER, DEFAULT_SIZE, grid_world

        self.world = grid_world(str(data), split, tuple(size or DEFAULT_SIZE), DEFAULT_BORDER if border is None else border)
        self.actor = actor
        self.walks = None

    def moves_at(self, grids, s, y, x, last, rng, step, steps):
        from training.rl.grid_env import GridWalks

        if step == 0 or self.walks is None or self.walks.n != len(s):
            self.walks = GridWalks(self.world, len(s), steps, "delta", "center")
            self.walks.reset(None, np.stack([s, y, x], 1))
        else:
            self.walks.s, self.walks.y, self.walks.x = np.asarray(s), np.asarray(y), np.asarray(x)
            self.walks.moved, self.walks.step_count = np.asarray(last), step
            self.walks._see()
        return MOVES[np.asarray(self.actor(self.walks.observation(), self.walks.info(), self))]
