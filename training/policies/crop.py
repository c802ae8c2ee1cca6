"""The policies that read the crop: the trained HydraNet and the depth parallax rule.

    from training.policies.crop import ModelPolicy, Parallax
    policy = ModelPolicy("runs/policy/best.pt", soft=True, none_threshold=0.1)
    move = policy.decide(context)          # (dh, dv); context as in training.live.policies

Registered by name in training.live.policies (POLICIES["model"], POLICIES["parallax"]).
"""

from __future__ import annotations

import numpy as np
import torch

from training.crops.reader import SIZE, decode_crops, load_crops
from training.net.checkpoint import load_policy_model
from training.net.model import two_view_input
from training.policies.moves import Context, axis_moves
from training.policies.parallax import ParallaxRule


class ModelPolicy:
    """HydraNet on the live crop, at the input size it was trained on. Per axis the largest class
    wins (`axis_moves`, with the label spec's none threshold for soft labels). Face lost: with
    `acts_when_lost` (a model trained on undetected cells too) it decides on the crop at the
    projected face box; otherwise, or without that crop, it undoes the last move. A two-view model
    (`views == 2`) also reads the previous view's crop and the last move (`context.previous`)."""

    name = "model"
    acts_when_lost = False

    def __init__(self, checkpoint: str, soft: bool = False, none_threshold: float = 0.0, device: str = "cpu",
                 acts_when_lost: bool = False):
        model, state = load_policy_model(checkpoint, device)  # plain data only: a checkpoint cannot run code
        self._bind(model, tuple(state["config"].get("input_size") or SIZE), none_threshold if soft else 0.0, device)
        self.label_column = state["label_column"]
        self.acts_when_lost = acts_when_lost

    @classmethod
    def wrap(cls, model: torch.nn.Module, input_size: tuple[int, int], none_threshold: float, device) -> "ModelPolicy":
        """The policy of a model in memory (the trainer's, for replay-based model selection)."""
        policy = cls.__new__(cls)
        policy._bind(model, tuple(input_size), none_threshold, device)
        return policy

    def _bind(self, model, input_size, none_threshold, device) -> None:
        self.model, self.input_size, self.none_threshold, self.device = model, input_size, none_threshold, device
        self.views = getattr(getattr(model, "args", None), "views", 1)

    @torch.no_grad()
    def moves(self, images: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """Moves for a batch of normalised images (B, 3, H, W)."""
        self.model.eval()
        out = self.model(images.to(self.device))
        return tuple(axis_moves(torch.softmax(out[a].float(), -1).cpu().numpy(), self.none_threshold) for a in ("h", "v"))

    def decide(self, ctx: Context) -> tuple[int, int]:
        crops = ctx.crops or (ctx.projected if self.acts_when_lost else None)
        if crops is None:
            return -ctx.last_move[0], -ctx.last_move[1]
        image, _ = decode_crops(*crops, size=self.input_size)
        if self.views == 2:
            previous = decode_crops(*ctx.previous, size=self.input_size)[0] if ctx.previous else image
            image = two_view_input(image[None], previous[None], torch.tensor([ctx.last_move]),
                                   torch.tensor([ctx.previous is not None]))[0]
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


class ParallaxMemory(Parallax):
    """The parallax rule with the drone's memory of lost faces (`Context.avoid`): a move onto a cell where this
    episode saw no face becomes stay. The fair baseline beside a net flown with `--avoid-lost`."""

    name = "parallax-memory"

    def decide(self, ctx: Context) -> tuple[int, int]:
        move = super().decide(ctx)
        return (0, 0) if ctx.crops is not None and move in ctx.avoid else move
