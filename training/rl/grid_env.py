"""ActiveFaceGrid-v0: the recorded grids of a version as a Gymnasium env, one walk or many in one numpy call.

    import gymnasium as gym
    import training.env  # noqa: F401  (registers ActiveFace-v0 and ActiveFaceGrid-v0)
    env = gym.make("ActiveFaceGrid-v0", data="data/policy/latest", split="train")
    obs, info = env.reset(seed=0)
    envs = gym.make_vec("ActiveFaceGrid-v0", num_envs=256, vectorization_mode="vector_entry_point", data="data/policy/latest")
    obs, info = envs.reset(seed=0)                                 # obs["face"]: (256, H, W, 3) uint8
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    from training.rl.grid_env import SB3GridVecEnv                 # the same walks as a stable-baselines3 VecEnv

**What it is:** replay (training/offline/walks.py) as an env. A walk starts on a recorded cell of a split's scene and
each move goes one grid cell; a move off the grid is blocked on that axis. It steps as fast as numpy, with the
crops the sweep stored at every cell (training/trial/cache.py: decoded once, resized to `size`, memory-mapped).

**Observation:** ActiveFace-v0's keys, dtypes and meaning (training/env.py), with crops at `size` (H, W):
- `face` (H, W, 3) uint8 and `depth` (H, W) uint16 mm: the cell's stored crops (depth kept in the cache's
  steps of DEPTH_MAX_MM / 255, about 16 mm); a cell the sweep stored no crop for shows zeros.
- `detected` 0/1, `features` (the face pipeline's outputs at the cell, as the scores table has them), `left` (moves
  left before truncation), `avoid` (9,) int8: 1 for a move onto a cell where this walk saw no face.

**Actions and rewards:** as ActiveFace-v0: `Discrete(9)` (training.policies.moves.MOVES) or `MultiDiscrete([3, 3])`
with `actions="multi"`; `reward="delta"` (change of the true-identity score; 0 where the face is lost) or `"score"`.

**Starts:** `start="center"` (the detected centre cells of each scene) or `"interior"` (every detected cell at least
`border` cells from each edge), as replay's start sets; each reset draws one with the env's `np_random`, or takes
`options={"start": (scene row, gy, gx)}` (the vector env: `options={"starts": (N, 3) array}`); `scenes` (grid rows)
keeps the drawn starts to those scenes (RL holds train scenes out this way).

**Ending:** never terminated; truncated after `steps` moves. `info`: `true_score`, `score` (nearest gallery
embedding's), `correct`, `detected`, the cell (`scene`, `gy`, `gx`), `step`, `moved` (the move made, a blocked axis
0: what a walk undoes where the face is lost) and `parallax` (the depth rule's move on the full-size depth crop,
what the parallax baseline flies: not privileged, the drone computes it from its own crop). No other cell's score.

**Vector env:** GridVectorEnv steps every walk in one call and resets all of them when they end together (every walk
has `steps` moves): `autoreset_mode` SAME_STEP, with `final_obs` and `final_info` in the step's info.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from core.errors import ArgumentError
from labelers.plan import MOVES
from training.offline.walks import load_grids, starts
from training.trial.cache import FEATURES

GRID_ENV_ID = "ActiveFaceGrid-v0"
REWARDS = ("delta", "score")
ACTIONS = ("discrete", "multi")
GRID_STARTS = ("center", "interior")
SPLITS = ("train", "val")
DEFAULT_SIZE = (48, 40)  # the trial nets' crop size (training.trial.settings.TrialArgs.size)
DEFAULT_BORDER = 3  # interior starts as the trial replay bench has them (training.trial.replay.REPLAY_BORDER)


class GridWorld:
    """A split's grids, crop cache and start cells, shared by every env over them in a process (`grid_world`)."""

    def __init__(self, data: str, split: str, size: tuple[int, int], border: int, workers: int = 2, progress: bool = True):
        from schemas.info import open_version
        from training.trial.cache import crop_cache

        self.version = open_version(data)
        self.grids = load_grids(self.version, split, border)
        self.cache = crop_cache(self.version, split, size, workers, progress)
        row = {int(s): i for i, s in enumerate(self.grids.scene_ids)}
        cells = self.cache.cells
        self.index = np.full(self.grids.shape, -1, np.int64)  # (S, rows, cols) -> cache row, -1 without a stored crop
        self.index[[row[int(c)] for c in cells[:, 0]], cells[:, 1], cells[:, 2]] = np.arange(len(cells))
        self.parallax_index = np.zeros(self.grids.shape, np.int64)  # the depth rule's move per cell, index into MOVES
        stored = self.index >= 0
        moves = self.cache.parallax[self.index[stored]].astype(np.int64)
        self.parallax_index[stored] = move_index(moves[:, 0], moves[:, 1])
        self.starts = {}
        for which in GRID_STARTS:
            cells = starts(self.grids, which)
            self.starts[which] = cells[self.grids.detected[cells[:, 0], cells[:, 1], cells[:, 2]]]
        self.size = tuple(size)

    def view(self, s: np.ndarray, y: np.ndarray, x: np.ndarray) -> dict:
        """The batched observation of the views at cells (s, y, x): crops, detected, features (no `left`, `avoid`)."""
        row = self.index[s, y, x]
        has = row >= 0
        taken = np.where(has, row, 0)
        face = np.asarray(self.cache.rgb[taken])
        depth = cache_depth_mm(np.asarray(self.cache.depth[taken]))
        features = self.cache.features[taken]
        if not has.all():
            face[~has], depth[~has], features[~has] = 0, 0, 0
        return {"face": face, "depth": depth, "detected": self.grids.detected[s, y, x].astype(np.int64), "features": features}


def move_index(dh: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """Index into MOVES of moves (dh, dv): MOVES runs dv over (0, -1, 1), and within each dh over (0, -1, 1)."""
    position = np.array([0, 2, 1])  # of d % 3: 0 -> 0, 1 (d = 1) -> 2, 2 (d = -1) -> 1
    return position[np.asarray(dv) % 3] * 3 + position[np.asarray(dh) % 3]


@functools.cache
def _depth_steps_mm() -> np.ndarray:
    from training.crops.reader import DEPTH_MAX_MM

    return np.rint(np.arange(256) * (DEPTH_MAX_MM / 255.0)).astype(np.uint16)


def cache_depth_mm(depth_u8: np.ndarray) -> np.ndarray:
    """uint16 mm of depth in the crop cache's uint8 steps (training.trial.cache.depth_to_u8 reads them back exactly)."""
    return _depth_steps_mm()[depth_u8]


def undo_moves(moved: np.ndarray) -> np.ndarray:
    """Indices into MOVES of the moves that undo `moved` (N, 2): where a walk goes back when its face is lost."""
    return move_index(-moved[:, 0], -moved[:, 1])


@functools.cache
def grid_world(data: str, split: str, size: tuple[int, int], border: int) -> GridWorld:
    return GridWorld(data, split, size, border)


def _check(split, size, start, steps, actions, reward, border) -> tuple[int, int]:
    for name, value, allowed in (("split", split, SPLITS), ("start", start, GRID_STARTS), ("actions", actions, ACTIONS),
                                 ("reward", reward, REWARDS)):
        if value not in allowed:
            raise ArgumentError(f"ActiveFaceGrid {name}={value!r}; choose one of {list(allowed)}")
    if not (_is_int(steps) and 1 <= steps <= 1000 and _is_int(border) and 0 <= border <= 100):
        raise ArgumentError(f"ActiveFaceGrid steps={steps!r}, border={border!r}: need integers, 1 <= steps <= 1000 and 0 <= border <= 100")
    try:
        height, width = (int(n) for n in size)
    except (TypeError, ValueError):
        raise ArgumentError(f"ActiveFaceGrid size={size!r}: need (height, width), e.g. (48, 40)") from None
    if not (16 <= height <= 512 and 16 <= width <= 512):
        raise ArgumentError(f"ActiveFaceGrid size={size!r}: height and width between 16 and 512")
    return height, width


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def observation_space(size: tuple[int, int], steps: int) -> spaces.Dict:
    height, width = size
    return spaces.Dict({
        "face": spaces.Box(0, 255, (height, width, 3), np.uint8),
        "depth": spaces.Box(0, np.iinfo(np.uint16).max, (height, width), np.uint16),
        "detected": spaces.Discrete(2),
        "features": spaces.Box(-np.inf, np.inf, (len(FEATURES),), np.float32),
        "left": spaces.Discrete(steps + 1),
        "avoid": spaces.MultiBinary(len(MOVES)),
    })


class GridWalks:
    """N walks over a GridWorld, stepped together: the state both envs keep."""

    def __init__(self, world: GridWorld, n: int, steps: int, reward: str, start: str, scenes=None):
        self.world, self.n, self.steps, self.reward, self.start = world, n, steps, reward, start
        self.pool = world.starts[start]
        if scenes is not None:  # grid rows the drawn starts come from
            self.pool = self.pool[np.isin(self.pool[:, 0], np.asarray(scenes, np.int64))]
        _, rows, cols = world.grids.shape
        self.s = self.y = self.x = np.zeros(n, np.int64)
        self.moved = np.zeros((n, 2), np.int64)
        self.step_count = 0
        self.lost = np.zeros((n, rows, cols), bool)

    def reset(self, rng: np.random.Generator, cells: np.ndarray | None = None) -> None:
        if cells is None:
            if not len(self.pool):
                raise ArgumentError(f"{self.world.version.path}: no detected {self.start} start in the {self.world.grids.split} grids")
            cells = self.pool[rng.integers(0, len(self.pool), self.n)]
        cells = np.asarray(cells, np.int64).reshape(-1, 3)
        shape = self.world.grids.shape
        if len(cells) != self.n or (cells < 0).any() or (cells >= np.array(shape)).any():
            raise ArgumentError(f"starts {cells.tolist()[:3]}...: need {self.n} cells (scene row, gy, gx) inside grids of shape {shape}")
        self.s, self.y, self.x = cells[:, 0].copy(), cells[:, 1].copy(), cells[:, 2].copy()
        self.moved[:] = 0
        self.step_count = 0
        self.lost[:] = False
        self._see()

    def _see(self) -> None:
        w = np.arange(self.n)
        self.lost[w, self.y, self.x] |= ~self.world.grids.detected[self.s, self.y, self.x]

    def move(self, index: np.ndarray) -> np.ndarray:
        """Make the moves (MOVES indices, (N,)); (N,) rewards."""
        _, rows, cols = self.world.grids.shape
        before = self.world.grids.score[self.s, self.y, self.x]
        nx = np.clip(self.x + MOVES[index, 0], 0, cols - 1)
        ny = np.clip(self.y + MOVES[index, 1], 0, rows - 1)
        self.moved = np.stack([nx - self.x, ny - self.y], 1)
        self.x, self.y = nx, ny
        self.step_count += 1
        self._see()
        after = self.world.grids.score[self.s, self.y, self.x]
        return (after - before if self.reward == "delta" else after).astype(np.float64)

    def observation(self) -> dict:
        obs = self.world.view(self.s, self.y, self.x)
        _, rows, cols = self.world.grids.shape
        ty = np.clip(self.y[:, None] + MOVES[None, :, 1], 0, rows - 1)
        tx = np.clip(self.x[:, None] + MOVES[None, :, 0], 0, cols - 1)
        avoid = self.lost[np.arange(self.n)[:, None], ty, tx].astype(np.int8)
        return obs | {"left": np.full(self.n, self.steps - self.step_count, np.int64), "avoid": avoid}

    def info(self) -> dict:
        g, s, y, x = self.world.grids, self.s, self.y, self.x
        nearest = g.nearest[s, y, x] if g.nearest is not None else g.score[s, y, x]
        return {"true_score": g.score[s, y, x].astype(np.float64), "score": nearest.astype(np.float64), "correct": g.correct[s, y, x],
                "detected": g.detected[s, y, x], "scene": g.scene_ids[s].astype(np.int64), "gy": y.copy(), "gx": x.copy(),
                "step": np.full(self.n, self.step_count, np.int64), "moved": self.moved.copy(),
                "parallax": self.world.parallax_index[s, y, x]}


def _action_indices(actions, kind: str, n: int, space) -> np.ndarray:
    array = np.asarray(actions)
    if array.dtype == bool or not np.issubdtype(array.dtype, np.integer):
        raise ArgumentError(f"actions {actions!r} are not in {space} (integer actions only)")
    if kind == "discrete":
        array = array.reshape(n)
        if ((array < 0) | (array >= len(MOVES))).any():
            raise ArgumentError(f"actions {array.tolist()[:8]} are not in {space}")
        return array.astype(np.int64)
    array = array.reshape(n, 2)
    if ((array < 0) | (array > 2)).any():
        raise ArgumentError(f"actions {array.tolist()[:8]} are not in {space}")
    return move_index(array[:, 0] - 1, array[:, 1] - 1)


class ActiveFaceGridEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, data: str, split: str = "val", steps: int = 10, size: tuple[int, int] = DEFAULT_SIZE, start: str = "center",
                 actions: str = "discrete", reward: str = "delta", border: int = DEFAULT_BORDER, scenes=None):
        size = _check(split, size, start, steps, actions, reward, border)
        self.walks = GridWalks(grid_world(str(data), split, size, border), 1, steps, reward, start, scenes)
        self.actions, self.steps = actions, steps
        self.observation_space = observation_space(size, steps)
        self.action_space = spaces.Discrete(len(MOVES)) if actions == "discrete" else spaces.MultiDiscrete([3, 3])
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = (options or {}).get("start")
        self.walks.reset(self.np_random, None if start is None else np.asarray(start)[None])
        self._started = True
        return self._one(self.walks.observation()), self._one(self.walks.info())

    def step(self, action):
        if not self._started:
            raise ArgumentError("ActiveFaceGridEnv.step() before reset(): call reset() first")
        if self.walks.step_count >= self.steps:
            raise ArgumentError(f"ActiveFaceGridEnv.step() after the walk was truncated ({self.steps} steps): call reset() first")
        if not self.action_space.contains(np.asarray(action) if self.actions == "multi" else action) or np.asarray(action).dtype == bool:
            raise ArgumentError(f"action {action!r} is not in {self.action_space} (integer actions only)")
        reward = self.walks.move(_action_indices(action, self.actions, 1, self.action_space))
        return (self._one(self.walks.observation()), float(reward[0]), False, self.walks.step_count >= self.steps,
                self._one(self.walks.info()))

    @staticmethod
    def _one(batch: dict) -> dict:
        """The first (only) walk's entries of a batched observation or info, as one env gives them."""
        out = {key: value[0] for key, value in batch.items()}
        for key, value in out.items():
            if np.ndim(value) == 0:
                out[key] = bool(value) if isinstance(value, np.bool_) else value.item()
        return out


class GridVectorEnv(VectorEnv):
    """`num_envs` walks of ActiveFaceGrid-v0 in one numpy call per step (the id's vector_entry_point)."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, data: str, num_envs: int = 256, split: str = "val", steps: int = 10, size: tuple[int, int] = DEFAULT_SIZE,
                 start: str = "center", actions: str = "discrete", reward: str = "delta", border: int = DEFAULT_BORDER,
                 scenes=None):
        size = _check(split, size, start, steps, actions, reward, border)
        if not (_is_int(num_envs) and 1 <= num_envs <= 1 << 20):
            raise ArgumentError(f"GridVectorEnv num_envs={num_envs!r}: need an integer between 1 and {1 << 20}")
        self.num_envs, self.steps, self.actions = int(num_envs), steps, actions
        self.walks = GridWalks(grid_world(str(data), split, size, border), self.num_envs, steps, reward, start, scenes)
        self.single_observation_space = observation_space(size, steps)
        self.single_action_space = spaces.Discrete(len(MOVES)) if actions == "discrete" else spaces.MultiDiscrete([3, 3])
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(int(np.ravel(seed)[0]))
        given = (options or {}).get("starts")
        self.walks.reset(self.np_random, given)
        self._started = True
        return self.walks.observation(), self.walks.info()

    def step(self, actions):
        if not self._started:
            raise ArgumentError("GridVectorEnv.step() before reset(): call reset() first")
        reward = self.walks.move(_action_indices(actions, self.actions, self.num_envs, self.action_space))
        obs, info = self.walks.observation(), self.walks.info()
        done = self.walks.step_count >= self.steps
        truncated = np.full(self.num_envs, done)
        if done:  # every walk ends together: reset all, the last views in final_obs / final_info (SAME_STEP autoreset)
            final_obs, final_info = obs, info
            self.walks.reset(self.np_random)
            obs, info = self.walks.observation(), self.walks.info()
            info = info | {"final_obs": final_obs, "final_info": final_info, "_final_obs": truncated.copy(), "_final_info": truncated.copy()}
        return obs, reward, np.zeros(self.num_envs, bool), truncated, info
