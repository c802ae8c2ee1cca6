"""A trial net as a live policy: the same crops, resized and scaled as in its cache, one decision per view.

    from training.trial.policy import TrialPolicy
    policy = TrialPolicy("runs/trials/rgbd-value-s0/trial.pt")
    move = policy.decide(context)         # context: training.policies.moves.Context

`activeface-eval --checkpoint <trial.pt>` flies it as the `model` policy (training.live.policies
picks this class for a trial checkpoint). Face lost: a net trained with `--lost` decides on the crop
at the projected face box; otherwise it undoes the last move, as every crop policy does. A net that
reads `left` is told the episode's moves left (capped at the walk length it was trained for), and with one
move left adds its checkpoint's stay margin to stay's output (training.trial.margin).
"""

from __future__ import annotations

import numpy as np
import torch

from schemas.inputs import InputError
from schemas.samples import decode_depth, decode_face
from training.crops.reader import fit_crops
from training.policies.moves import MOVES, Context
from training.trial.cache import FEATURES, depth_to_u8
from training.trial.net import decide, load_trial, with_stay_margin


class TrialPolicy:
    name = "model"

    def __init__(self, checkpoint: str, acts_when_lost: bool | None = None, **_ignored):
        self.net, self.inputs, state = load_trial(checkpoint)
        self.args = self.net.args
        self.planned = int(state.get("steps", 10))  # moves per walk it was trained for: more left reads as that many
        self.last_margin = float(state.get("last_margin", 0.0))  # added to stay's output with one move left
        self.acts_when_lost = self.args.acts_when_lost if acts_when_lost is None else acts_when_lost
        self.label_column = f"trial:{self.args.target}"

    @torch.no_grad()
    def moves(self, rgb: np.ndarray, depth: np.ndarray, features: np.ndarray, left: np.ndarray | None = None) -> np.ndarray:
        """(B, 2) moves of a batch of uint8 crops at the net's size, raw features (B, len(FEATURES)) and moves left (B,)."""
        out = self.net(*self.inputs.tensors(rgb, depth, features, left))
        if left is not None and self.last_margin:
            last = torch.as_tensor(np.asarray(left) == 1)
            out = torch.where(last[:, None], with_stay_margin(out, self.last_margin), out.float())
        return decide(self.net, out)

    def _move(self, rgb: np.ndarray, depth_mm: np.ndarray, features, left: int | None) -> tuple[int, int]:
        if self.args.features and features is None:
            raise InputError(f"this trial net reads {list(self.args.features)}, which this caller does not pass")
        rgb, depth_mm = fit_crops(rgb, depth_mm, self.args.size)
        row = np.zeros((1, len(FEATURES)), np.float32) if features is None else np.asarray(features, np.float32)[None]
        left = None if left is None else np.array([min(int(left), self.planned)])
        dh, dv = self.moves(rgb[None], depth_to_u8(depth_mm)[None], row, left)[0]
        return int(dh), int(dv)

    def decide(self, ctx: Context) -> tuple[int, int]:
        crops = ctx.crops or (ctx.projected if self.acts_when_lost else None)
        if crops is None:
            return -ctx.last_move[0], -ctx.last_move[1]
        return self._move(decode_face(crops[0]), decode_depth(crops[1]), ctx.features, ctx.left)

    def action(self, observation: dict) -> int:
        """The Discrete(9) action of ActiveFaceEnv (training/env.py) for one of its observations (face and depth crops,
        cell features, moves left): the index of the net's move in MOVES. Face lost and not trained for it: 0 (stay)."""
        if not observation["detected"] and not self.acts_when_lost:
            return 0
        return MOVES.index(self._move(np.asarray(observation["face"]), np.asarray(observation["depth"]), observation.get("features"),
                                      observation.get("left")))
