"""Moves and decisions shared by every policy: the 9 moves, class probabilities to moves, the context.

    from training.policies.moves import MOVES, Context, axis_moves, none_threshold_of
    dh = axis_moves(probs_h, none_threshold_of(spec))    # (N,) in {-1, 0, +1}
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from labelers.rules import SOFT_RULES

MOVES = [(dh, dv) for dv in (0, -1, 1) for dh in (0, -1, 1)]  # stay first: ties keep the drone still
CLASS_TO_MOVE = (-1, 0, 1)  # [negative, none, positive] = [left/down, none, right/up]


def none_threshold_of(spec: dict) -> float:
    """The none threshold a label spec (as info.json records it) sets for decisions; 0 for hard labels."""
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
    projected: tuple[bytes, bytes] | None = None  # face lost: the crops at the projected face box, when asked for
    previous: tuple[bytes, bytes] | None = None  # the previous view's crops (None at the first step or where it lost the face)
    features: np.ndarray | None = None  # the face pipeline's outputs at this view (training.trial.cache.FEATURES order)
    left: int | None = None  # the moves left in the episode, this one included (the drone's own clock)
    avoid: frozenset = frozenset()  # moves from here onto a cell where the drone saw no face this episode (its own memory)
