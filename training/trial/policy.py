"""A trial net as a live policy: the same crops, resized and scaled as in its cache, one decision per view.

    from training.trial.policy import TrialPolicy
    policy = TrialPolicy("runs/trials/rgbd-value-s0/trial.pt")
    move = policy.decide(context)         # context: training.policies.moves.Context

`activeface-eval --checkpoint <trial.pt>` flies it as the `model` policy (training.live.policies
picks this class for a trial checkpoint). Face lost: a net trained with `--lost` decides on the crop
at the projected face box; otherwise it undoes the last move, as every crop policy does. A net that
reads `left` is told the episode's moves left (capped at the walk length it was trained for), and with one
move left adds its checkpoint's stay margin to stay's output (training.trial.margin). A net trained with
`--avoid-lost` takes its best move onto no cell where the episode has lost the face (`Context.avoid`; the
env's `avoid` mask), and on the last move its first move or stay, as its replay walks do
(training.offline.walks.RememberingPolicy).
"""

from __future__ import annotations

import numpy as np
import torch

from schemas.inputs import InputError
from schemas.samples import decode_depth, decode_face
from training.crops.reader import fit_crops
from training.policies.moves import MOVES, Context
from training.trial.cache import FEATURES, depth_to_u8
from training.trial.net import TrialCheckpointError, decide, load_trial, ranked_moves, with_stay_margin


class TrialPolicy:
    name = "model"

    def __init__(self, checkpoint: str, acts_when_lost: bool | None = None, **_ignored):
        self.net, self.inputs, state = load_trial(checkpoint)
        if "memory" in state:
            raise TrialCheckpointError(f"{checkpoint}: a memory actor's checkpoint; fly it with training.rl.actor.MemoryPolicy "
                                       "(activeface-eval picks it)")
        self.args = self.net.args
        self.planned = int(state.get("steps", 10))  # moves per walk it was trained for: more left reads as that many
        self.last_margin = float(state.get("last_margin", 0.0))  # added to stay's output with one move left
        self.avoid_lost = bool(state.get("avoid_lost", False))  # never back onto a cell where the face was lost
        self.acts_when_lost = self.args.acts_when_lost if acts_when_lost is None else acts_when_lost
        self.label_column = f"trial:{self.args.target}"

    @torch.no_grad()
    def outputs(self, rgb: np.ndarray, depth: np.ndarray, features: np.ndarray, left: np.ndarray | None = None) -> torch.Tensor:
        """(B, outputs) of a batch of uint8 crops at the net's size, raw features (B, len(FEATURES)) and moves left (B,),
        with the stay margin where one move is left."""
        out = self.net(*self.inputs.tensors(rgb, depth, features, left))
        if left is not None and self.last_margin:
            last = torch.as_tensor(np.asarray(left) == 1)
            out = torch.where(last[:, None], with_stay_margin(out, self.last_margin), out.float())
        return out

    def moves(self, rgb: np.ndarray, depth: np.ndarray, features: np.ndarray, left: np.ndarray | None = None) -> np.ndarray:
        """(B, 2) moves of a batch (as `outputs`)."""
        return decide(self.net, self.outputs(rgb, depth, features, left))

    def _move(self, rgb: np.ndarray, depth_mm: np.ndarray, features, left: int | None, avoid=frozenset()) -> tuple[int, int]:
        if self.args.features and features is None:
            raise InputError(f"this trial net reads {list(self.args.features)}, which this caller does not pass")
        rgb, depth_mm = fit_crops(rgb, depth_mm, self.args.size)
        row = np.zeros((1, len(FEATURES)), np.float32) if features is None else np.asarray(features, np.float32)[None]
        shown = None if left is None else np.array([min(int(left), self.planned)])  # what the net is told
        out = self.outputs(rgb[None], depth_to_u8(depth_mm)[None], row, shown)
        if self.avoid_lost and avoid:  # the best move onto no lost cell; every one lost: the best anyway
            ranked = [MOVES[i] for i in ranked_moves(out)[0]]
            if left == 1:  # the last move: the first one, else stay (as training.offline.walks.RememberingPolicy)
                ranked = [m for m in ranked if m in (ranked[0], (0, 0))]
            return next((m for m in ranked if m not in avoid), ranked[0])
        dh, dv = decide(self.net, out)[0]
        return int(dh), int(dv)

    def decide(self, ctx: Context) -> tuple[int, int]:
        crops = ctx.crops or (ctx.projected if self.acts_when_lost else None)
        if crops is None:
            return -ctx.last_move[0], -ctx.last_move[1]
        return self._move(decode_face(crops[0]), decode_depth(crops[1]), ctx.features, ctx.left, ctx.avoid)

    def action(self, observation: dict) -> int:
        """The Discrete(9) action of ActiveFaceEnv (training/env.py) for one of its observations (face and depth crops,
        cell features, moves left, the `avoid` mask): the index of the net's move in MOVES. Face lost and not trained for
        it: 0 (stay)."""
        if not observation["detected"] and not self.acts_when_lost:
            return 0
        mask = observation.get("avoid")
        avoid = frozenset() if mask is None else frozenset(m for m, flag in zip(MOVES, np.asarray(mask)) if flag)
        return MOVES.index(self._move(np.asarray(observation["face"]), np.asarray(observation["depth"]), observation.get("features"),
                                      observation.get("left"), avoid))
