"""Closed-loop policies, registered by name: model, stay, random, oracle, parallax, parallax-memory.

    from training.live.policies import POLICIES, make_policy
    policy = make_policy("model", checkpoint="runs/ec-efficientnet_b0-depth/best.pt")   # or "stay", "oracle", ...
    move = policy.decide(context)              # (dh, dv), each in {-1, 0, +1}

A policy sees a `Context`: the current live view (crop bytes, or None when the face is
lost), the previous move, a generator, and `look(dh, dv)` (privileged: render and score
a neighbouring position, used by the oracle only).
"""

from __future__ import annotations

import importlib
from typing import Callable

import numpy as np

from core.registry import Registry, UnknownName
from training.policies.moves import MOVES, Context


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


def _model(**kwargs):
    from training.trial.net import is_trial

    if kwargs.get("checkpoint") and is_trial(kwargs["checkpoint"]):  # a trial net (python -m training.trial), or a memory actor
        from training.rl.actor import MemoryPolicy, is_memory
        from training.trial.policy import TrialPolicy

        return MemoryPolicy(**kwargs) if is_memory(kwargs["checkpoint"]) else TrialPolicy(**kwargs)
    from training.policies.crop import ModelPolicy

    return ModelPolicy(**kwargs)


def _parallax(**kwargs):
    from training.policies.crop import Parallax

    return Parallax(**kwargs)


def _parallax_memory(**kwargs):
    from training.policies.crop import ParallaxMemory

    return ParallaxMemory(**kwargs)


# name -> factory(**kwargs) -> policy; the crop policies import torch and OpenCV only when made
POLICIES: Registry[Callable] = Registry("policy", {"model": _model, "stay": Stay, "random": RandomPolicy, "oracle": Oracle,
                                                    "parallax": _parallax, "parallax-memory": _parallax_memory})


def make_policy(name: str, **kwargs):
    """A policy by name; only `model` takes arguments (checkpoint, soft, none_threshold).

    `package.module:Name` names your own policy: an object with `decide(context) -> (dh, dv)`, or a
    class or function that returns one when called without arguments (e.g. an adapter around a
    Stable-Baselines3 agent). Workers import it by that name, so it must live in an importable module."""
    if ":" not in name:
        return POLICIES[name](**kwargs)
    module, _, attribute = name.partition(":")
    try:
        target = getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError) as exc:
        raise UnknownName(f"policy {name!r}: cannot import it ({exc}); use package.module:Name of an importable module") from exc
    policy = target() if isinstance(target, type) or (callable(target) and not hasattr(target, "decide")) else target
    if not callable(getattr(policy, "decide", None)):
        raise UnknownName(f"policy {name!r} has no decide(context) method")
    return policy


def is_policy_name(name: str) -> bool:
    """A registered policy, or a `package.module:Name` of one's own."""
    return name in POLICIES or ":" in name
