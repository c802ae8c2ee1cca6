"""ActiveFaceEnv: a Gymnasium environment over the live simulator, the scenes the evaluator flies.

    import gymnasium as gym
    env = gym.make("training.env:ActiveFace-v0", data="data/smoke/latest", steps=10)
    obs, info = env.reset(seed=0)           # obs: {"face": (H, W, 3) uint8, "depth": (H, W) uint16 mm, "detected": 0/1, "features"}
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    frame = env.render()                    # the drone camera's RGB frame (render_mode="rgb_array")
    env = gym.make(..., render_mode="rgb_array", annotate=True)   # frames with step, last move, score, detected drawn
    core.video.write_mp4(frames, "episode.mp4", fps=2)             # an episode's frames as an MP4 every browser plays

**Scenes:**
- Each episode stages a scene of the version's held-out (val) humans and objects from a seed drawn with `np_random`.
- With `start="center"`, `"cell"` or `"random"`, the placement is redrawn until the start view shows a face, as in `activeface-eval`.
- `scenario` swaps in another scenario pack.

**Actions:** `Discrete(9)`, or `MultiDiscrete([3, 3])` with `actions="multi"`.
- Discrete index i means the evaluator's move `training.policies.moves.MOVES[i]`: 0 is stay, then (-1, 0), (1, 0), (0, -1), ...
- In multi mode, (a_h, a_v) means the move (a_h - 1, a_v - 1).
- One move shifts the camera by the grid spacing per axis.

**Observation:**
- With a detected face: the face crop and depth crop the sweep would store for that view.
- Without one: the crops at the projected face box, with `detected` 0 (zeros when the face is out of view).
- `features`: the face pipeline's own outputs at the view (`training.trial.cache.FEATURES`: detected, detector
  confidence, face box as fractions of the frame, nearest-gallery distance and score; 0 without a detection), as a
  trial net reads them from the scores table. No ground truth: `info` has that, for rewards and logging only.
- `left`: the moves left before the episode is truncated (`steps` at reset, 1 before the last move).
- `avoid`: (9,) int8 over MOVES, 1 for a move onto a cell where this episode's views showed no face: the drone's own
  memory by odometry, what a trial net trained with `--avoid-lost` reads (training.trial.policy.TrialPolicy.action).
- With `views=2` (for two-view policies): also `previous_face`, `previous_depth` and `previous_detected` (the
  view before the last move; at the first step, the current view with `previous_detected` 0) and `last_move`
  ((dh, dv) in {-1, 0, 1}, (0, 0) at the first step).

**Reward:** `reward="delta"` (the default) is the change in true-identity score (exp(-d) to the person's own gallery, 0 without a detection). `reward="score"` is the new score itself.

**Ending:** an episode never terminates early; it is truncated after `steps` moves. `info` carries the score, the true score, the rank-1 `correct` flag, `detected`, the camera offsets and the start redraws.

**Speed:** a vector env runs one GL context per process; use `gymnasium.vector.AsyncVectorEnv` with `context="spawn"`.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from core.errors import ArgumentError
from schemas.info import open_version
from schemas.samples import decode_depth, decode_face
from training.live.episodes import EpisodeSetup, EpisodeWorker, LiveView, lost_moves, val_world
from training.live.settings import START_MODES
from training.policies.moves import MOVES
from training.trial.cache import FEATURES

ENV_ID = "ActiveFace-v0"
REWARDS = ("delta", "score")
ACTIONS = ("discrete", "multi")


class ActiveFaceEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, data: str, steps: int = 10, scenario: str | None = None, actions: str = "discrete", reward: str = "delta",
                 start: str = "center", max_redraws: int = 20, step_size: float | None = None, render_mode: str | None = None,
                 views: int = 1, annotate: bool = False):
        for name, value, allowed in (("actions", actions, ACTIONS), ("reward", reward, REWARDS), ("start", start, START_MODES),
                                     ("render_mode", render_mode, (None, *self.metadata["render_modes"]))):
            if value not in allowed:
                raise ArgumentError(f"ActiveFaceEnv {name}={value!r}; choose one of {list(allowed)}")
        if views not in (1, 2) or isinstance(views, bool):
            raise ArgumentError(f"ActiveFaceEnv views={views!r}; choose 1 (the current view) or 2 (also the previous one)")
        if not (_is_int(steps) and 1 <= steps <= 1000 and _is_int(max_redraws) and 0 <= max_redraws <= 1000):
            raise ArgumentError(f"ActiveFaceEnv steps={steps!r}, max_redraws={max_redraws!r}: need integers, "
                                "1 <= steps <= 1000 and 0 <= max_redraws <= 1000")
        if step_size is not None and not (isinstance(step_size, (int, float)) and not isinstance(step_size, bool)
                                          and math.isfinite(step_size) and 0 < step_size <= 1):
            raise ArgumentError(f"ActiveFaceEnv step_size={step_size!r}: must be a finite number of metres in (0, 1], or None for the grid spacing")
        version = open_version(data)
        resolved, gallery, pools = val_world(version.info, scenario)
        config = resolved.config
        self.setup = EpisodeSetup(resolved=resolved, gallery=gallery, pools=pools, policies=(), steps=steps,
                                  step_size=step_size or config.grid.spacing, start=start, checkpoint=None, soft=False,
                                  none_threshold=0.0, max_redraws=max_redraws, projected_crops=True)
        self.worker = EpisodeWorker(self.setup)
        self.steps, self.reward_kind, self.actions, self.render_mode = steps, reward, actions, render_mode
        height, width = config.face.crop_height, config.face.crop_width
        view_space = {
            "face": spaces.Box(0, 255, (height, width, 3), np.uint8),
            "depth": spaces.Box(0, np.iinfo(np.uint16).max, (height, width), np.uint16),
            "detected": spaces.Discrete(2),
            "features": spaces.Box(-np.inf, np.inf, (len(FEATURES),), np.float32),
        }
        if views == 2:
            view_space |= {f"previous_{k}": v for k, v in view_space.items()} | {"last_move": spaces.Box(-1, 1, (2,), np.int8)}
        self.observation_space = spaces.Dict(view_space | {"left": spaces.Discrete(steps + 1), "avoid": spaces.MultiBinary(len(MOVES))})
        self.views, self.annotate = views, bool(annotate)
        self._last_move: tuple[int, int] | None = None
        self.action_space = spaces.Discrete(len(MOVES)) if actions == "discrete" else spaces.MultiDiscrete([3, 3])
        self._view = self._staged = None
        self._position = (0, 0)
        self._lost: set[tuple[int, int]] = set()  # the cells where this episode's views showed no face
        self._step = self._redraws = 0
        self._previous: tuple[LiveView, tuple[int, int]] | None = None  # the view before the last move, and that move

    # ---- the Gymnasium API

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        attempt, _, self._staged, self._view = self.worker.first_view(int(self.np_random.integers(0, 2**63 - 1)))
        self._position, self._step, self._redraws = (0, 0), 0, attempt
        self._previous, self._last_move, self._lost = None, None, set()
        row = self._see()
        return self._observation(row), self._info(row)

    def step(self, action):
        if self._view is None:
            raise ArgumentError("ActiveFaceEnv.step() before reset(): call reset() first")
        if self._step >= self.steps:
            raise ArgumentError(f"ActiveFaceEnv.step() after the episode was truncated ({self.steps} steps): call reset() first")
        array = np.asarray(action)
        if array.dtype == bool or not np.issubdtype(array.dtype, np.integer) or not self.action_space.contains(
                array if self.actions == "multi" else action):
            raise ArgumentError(f"action {action!r} is not in {self.action_space} (integer actions only)")
        dh, dv = self.move(action)
        self._previous = (self._view(*self._position), (dh, dv))
        before = self._previous[0].true_score
        self._position = (self._position[0] + dh, self._position[1] + dv)
        self._step += 1
        self._last_move = (dh, dv)
        row = self._see()
        reward = row.true_score - before if self.reward_kind == "delta" else row.true_score
        return self._observation(row), float(reward), False, self._step >= self.steps, self._info(row)

    def render(self):
        if self.render_mode != "rgb_array" or self._staged is None:
            return None
        row = self._view(*self._position)
        frame = self.worker.camera_frame(self._staged, row)
        if not self.annotate:
            return frame
        from training.media.frames import StepNote, annotate_frame

        return annotate_frame(frame, StepNote("env", self._step, self._last_move, row.true_score, row.detected, "last move"))

    def close(self):
        self.worker.close()

    # ---- helpers

    def move(self, action) -> tuple[int, int]:
        """(dh, dv) of an action: MOVES[i] for Discrete(9), (a_h - 1, a_v - 1) for MultiDiscrete([3, 3])."""
        if self.actions == "discrete":
            return MOVES[int(action)]
        a_h, a_v = (int(a) for a in np.asarray(action).ravel())
        return a_h - 1, a_v - 1

    def _see(self) -> LiveView:
        """The view at the current position, remembered as lost when it shows no face (the `avoid` observation)."""
        row = self._view(*self._position)
        if not row.detected:
            self._lost.add(self._position)
        return row

    def _observation(self, row: LiveView) -> dict:
        obs = self._view_observation(row)
        if self.views == 2:
            before, move = self._previous or (row, (0, 0))
            previous = self._view_observation(before)
            if self._previous is None:
                previous["detected"] = 0
            obs |= {f"previous_{k}": v for k, v in previous.items()} | {"last_move": np.array(move, np.int8)}
        avoid = lost_moves(self._lost, *self._position)
        return obs | {"left": self.steps - self._step, "avoid": np.array([m in avoid for m in MOVES], np.int8)}

    def _view_observation(self, row: LiveView) -> dict:
        crops = row.crops or row.projected
        face_space = self.observation_space["face"]
        if crops is None:  # the face is behind the camera or off the frame
            face, depth = np.zeros(face_space.shape, np.uint8), np.zeros(self.observation_space["depth"].shape, np.uint16)
        else:
            face, depth = decode_face(crops[0]), decode_depth(crops[1])
        return {"face": face, "depth": depth, "detected": int(row.detected), "features": row.features.copy()}

    def _info(self, row: LiveView) -> dict:
        return {"true_score": row.true_score, "score": row.score, "correct": row.correct, "detected": row.detected,
                "offset_h": row.offset_h, "offset_v": row.offset_v, "step": self._step, "start_redraws": self._redraws,
                "human_id": self._staged.human.human_id}


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


gym.register(id=ENV_ID, entry_point="training.env:ActiveFaceEnv")
gym.register(id="ActiveFaceGrid-v0", entry_point="training.rl.grid_env:ActiveFaceGridEnv",
             vector_entry_point="training.rl.grid_env:GridVectorEnv")  # the recorded grids: training/rl/grid_env.py
