"""The memory actor (training/rl/memory.py) as a checkpoint, a replay policy and a live policy.

    from training.rl.actor import MemoryPolicy
    policy = MemoryPolicy("runs/rl/memory/memory.pt")   # activeface-eval --checkpoint memory.pt flies it as `model`
    policy.begin()                                      # each flight: an empty memory (the live evaluator calls it)
    move = policy.decide(context)                       # context: training.policies.moves.Context

A memory checkpoint (training.rl.memory.save_memory) is a trial checkpoint (training/trial/net.py) of kind MEMORY_KIND with the recurrent part's
weights under "memory": every reader of trial checkpoints opens it, and the live policy factory picks this class.
"""

from __future__ import annotations

import numpy as np
import torch

from labelers.plan import MOVES
from training.rl.memory import HIDDEN, Memory
from training.rl.shared import Head
from training.trial.net import MEMORY_KIND, checkpoint_state


def is_memory(path) -> bool:
    """Whether `path` is a memory actor's checkpoint (anything else: False)."""
    state = checkpoint_state(path)
    return isinstance(state, dict) and state.get("kind") == MEMORY_KIND


def load_memory(path) -> tuple:
    """(net, inputs, memory, state) of a memory checkpoint."""
    from training.trial.net import TrialCheckpointError, load_trial

    net, inputs, state = load_trial(path)
    if state.get("kind") != MEMORY_KIND or "memory" not in state:
        raise TrialCheckpointError(f"{path}: not a memory checkpoint of `activeface-rl memory`")
    seen, features = state["memory_inputs"]
    memory = Memory(int(seen), int(features))
    try:
        memory.load_state_dict(state["memory"])
    except RuntimeError as exc:
        raise TrialCheckpointError(f"{path}: its memory weights do not fit ({str(exc).splitlines()[0][:160]})") from exc
    return net, inputs, memory.eval(), state


class MemoryPolicy:
    """The memory actor flown live: one decision per view, its memory carried through the flight."""

    name = "model"

    def __init__(self, checkpoint: str, **_ignored):
        self.net, self.inputs, self.memory, state = load_memory(checkpoint)
        self.args = self.net.args
        self.head = Head(self.net)
        self.planned = int(state.get("steps", 10))
        self.margin = float(state.get("last_margin", 0.0))
        self.acts_when_lost = False
        self.label_column = "rl:memory"
        self.hidden = None

    def begin(self) -> None:
        self.hidden = torch.zeros(1, HIDDEN)

    @torch.no_grad()
    def decide(self, ctx) -> tuple[int, int]:
        from schemas.samples import decode_depth, decode_face
        from training.crops.reader import fit_crops
        from training.rl.grid_env import move_index
        from training.trial.cache import FEATURES, depth_to_u8

        if self.hidden is None:
            self.begin()
        left = min(int(ctx.left if ctx.left is not None else self.planned), self.planned)
        detected = ctx.crops is not None
        seen, features = torch.zeros(1, self.memory.seen_width), torch.zeros(1, self.memory.feature_width)
        if detected:
            rgb, depth = fit_crops(decode_face(ctx.crops[0]), decode_depth(ctx.crops[1]), self.args.size)
            raw = np.zeros((1, len(FEATURES)), np.float32) if ctx.features is None else np.asarray(ctx.features, np.float32)[None]
            images, feats = self.inputs.tensors(rgb[None], depth_to_u8(depth)[None], raw, np.array([left]) if self.args.reads_left else None)
            seen, features = self.net.look(images), feats[:, :feats.shape[1] - self.args.reads_left]
        last = torch.as_tensor(move_index(np.array([ctx.last_move[0]]), np.array([ctx.last_move[1]])))
        self.hidden, correction = self.memory.step(self.hidden, seen, features, torch.tensor([float(detected)]), last, left)
        if not detected:
            return -ctx.last_move[0], -ctx.last_move[1]
        dh, dv = MOVES[int((self.head.at(seen, features, left, self.margin) + correction).argmax(1))]
        return int(dh), int(dv)
