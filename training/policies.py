"""Closed-loop policies, registered by name: model, stay, random, oracle, parallax.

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

from training.data import SIZE, decode_crops, load_crops
from training.model import HydraNet, ModelArgs
from training.parallax import ParallaxRule

MOVES = [(dh, dv) for dv in (0, -1, 1) for dh in (0, -1, 1)]  # stay first: ties keep the drone still
CLASS_TO_MOVE = (-1, 0, 1)  # [negative, none, positive] = [left/down, none, right/up]


def none_threshold_of(spec: dict) -> float:
    """The none threshold a label spec (as info.json records it) sets for decisions; 0 for hard labels."""
    from labelers.spec import SOFT_RULES

    return float(spec.get("none_threshold") or 0.0) if spec.get("rule") in SOFT_RULES else 0.0


def axis_moves(probs: np.ndarray, none_threshold: float = 0.0) -> np.ndarray:
    """(N, 3) probabilities over [negative, none, positive] -> (N,) moves in {-1, 0, +1}.

    The largest class wins; an outer class is turned into none when the two outer
    probabilities tie or differ by less than `none_threshold` (the ss/ec spec's)."""
    probs = np.asarray(probs, dtype=np.float64)
    cls = probs.argmax(axis=1)
    gap = np.abs(probs[:, 2] - probs[:, 0])
    outer = cls != 1
    cls[outer & ((gap < none_threshold) | (gap == 0))] = 1
    return (cls - 1).astype(np.int8)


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
    """HydraNet on the live crop, at the input size it was trained on. Per axis the largest class
    wins (`axis_moves`, with the label spec's none threshold for soft labels). Face lost: undo the
    last move (the face was visible before it), else stay."""

    name = "model"

    def __init__(self, checkpoint: str, soft: bool = False, none_threshold: float = 0.0, device: str = "cpu"):
        state = torch.load(checkpoint, map_location=device, weights_only=False)
        model = HydraNet(ModelArgs(**{**state["model_args"], "pretrained": False})).to(device).eval()
        model.load_state_dict(state["model"])
        self._bind(model, tuple(state["config"].get("input_size") or SIZE), none_threshold if soft else 0.0, device)
        self.label_column = state["label_column"]

    @classmethod
    def wrap(cls, model: torch.nn.Module, input_size: tuple[int, int], none_threshold: float, device) -> "ModelPolicy":
        """The policy of a model in memory (the trainer's, for replay-based model selection)."""
        policy = cls.__new__(cls)
        policy._bind(model, tuple(input_size), none_threshold, device)
        return policy

    def _bind(self, model, input_size, none_threshold, device) -> None:
        self.model, self.input_size, self.none_threshold, self.device = model, input_size, none_threshold, device

    @torch.no_grad()
    def moves(self, images: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """Moves for a batch of normalised images (B, 3, H, W)."""
        self.model.eval()
        out = self.model(images.to(self.device))
        return tuple(axis_moves(torch.softmax(out[a].float(), -1).cpu().numpy(), self.none_threshold) for a in ("h", "v"))

    def decide(self, ctx: Context) -> tuple[int, int]:
        if ctx.crops is None:
            return -ctx.last_move[0], -ctx.last_move[1]
        image, _ = decode_crops(*ctx.crops, size=self.input_size)
        dh, dv = self.moves(image[None])
        return int(dh[0]), int(dv[0])


class Parallax:
    """Depth only: move away from the side the near occluder pixels sit on (`ParallaxRule`).
    Face lost: undo the last move, like the model."""

    name = "parallax"

    def __init__(self, rule: ParallaxRule | None = None):
        self.rule = rule or ParallaxRule()

    def decide(self, ctx: Context) -> tuple[int, int]:
        if ctx.crops is None:
            return -ctx.last_move[0], -ctx.last_move[1]
        _, depth_mm = load_crops(*ctx.crops)
        dh, dv = self.rule.moves(depth_mm[None])
        return int(dh[0]), int(dv[0])


POLICIES = {"model": ModelPolicy, "stay": Stay, "random": RandomPolicy, "oracle": Oracle, "parallax": Parallax}


def make_policy(name: str, **kwargs):
    """A policy by name; only `model` takes arguments (checkpoint, soft, none_threshold)."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; choose from {sorted(POLICIES)}")
    return POLICIES[name](**kwargs) if name == "model" else POLICIES[name]()
