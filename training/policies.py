"""Closed-loop policies, registered by name: model, stay, random, oracle.

    from training.policies import POLICIES, make_policy
    policy = make_policy("model", checkpoint="runs/ec-efficientnet_b0-depth/best.pt", version=version)
    move = policy.decide(context)              # (dh, dv), each in {-1, 0, +1}

A policy sees a `Context`: the current live view (crop bytes, or None when the face is
lost), the previous move, a generator, and `look(dh, dv)` (privileged: render and score
a neighbouring position, used by the oracle only).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from training.data import decode_crops
from training.model import HydraNet, ModelArgs

MOVES = [(dh, dv) for dv in (0, -1, 1) for dh in (0, -1, 1)]  # stay first: ties keep the drone still
CLASS_TO_MOVE = (-1, 0, 1)  # [negative, none, positive] = [left/down, none, right/up]


@dataclass
class Context:
    crops: tuple[bytes, bytes] | None  # (face.jpg, depth.png) of the current view; None = face lost
    last_move: tuple[int, int]
    rng: np.random.Generator
    look: Callable[[int, int], float]  # true-identity score after a move (0 when the face is lost)


class Stay:
    name = "stay"

    def decide(self, ctx: Context) -> tuple[int, int]:
        return 0, 0


class RandomPolicy:
    name = "random"

    def decide(self, ctx: Context) -> tuple[int, int]:
        return int(ctx.rng.integers(-1, 2)), int(ctx.rng.integers(-1, 2))


class Oracle:
    """Privileged: renders each of the 9 moves and keeps the best true-identity score (stay wins ties)."""

    name = "oracle"

    def decide(self, ctx: Context) -> tuple[int, int]:
        scores = [ctx.look(dh, dv) for dh, dv in MOVES]
        return MOVES[int(np.argmax(scores))]


class ModelPolicy:
    """HydraNet on the live crop. Hard labels: argmax per axis. Soft labels: none when the middle
    class wins or the outer probabilities differ by less than the spec's none threshold, else the
    larger side. Face lost: undo the last move (the face was visible before it), else stay."""

    name = "model"

    def __init__(self, checkpoint: str, soft: bool, none_threshold: float = 0.0, device: str = "cpu"):
        state = torch.load(checkpoint, map_location=device, weights_only=False)
        self.model = HydraNet(ModelArgs(**{**state["model_args"], "pretrained": False})).to(device).eval()
        self.model.load_state_dict(state["model"])
        self.soft, self.none_threshold, self.device = soft, none_threshold, device
        self.label_column = state["label_column"]

    def _axis(self, logits: torch.Tensor) -> int:
        probs = torch.softmax(logits.float(), dim=-1)
        cls = int(probs.argmax())
        if self.soft and cls != 1 and abs(float(probs[2] - probs[0])) < self.none_threshold:
            cls = 1
        return CLASS_TO_MOVE[cls]

    @torch.no_grad()
    def decide(self, ctx: Context) -> tuple[int, int]:
        if ctx.crops is None:
            return -ctx.last_move[0], -ctx.last_move[1]
        image, _ = decode_crops(*ctx.crops)
        out = self.model(image[None].to(self.device))
        return self._axis(out["h"][0]), self._axis(out["v"][0])


POLICIES = {"model": ModelPolicy, "stay": Stay, "random": RandomPolicy, "oracle": Oracle}


def make_policy(name: str, **kwargs):
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; choose from {sorted(POLICIES)}")
    return POLICIES[name](**kwargs) if name == "model" else POLICIES[name]()
