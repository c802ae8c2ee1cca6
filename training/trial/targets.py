"""Exact move values from the recorded grids: what the dynamic programme knows about every cell and move.

    from training.trial.targets import MoveValues, TARGETS
    values = MoveValues.of(grids.score, steps=10)     # final / soon (S, rows, cols, 9), best (S, rows, cols)
    values.value(soon_weight=0.1)                     # the value a value head regresses (ties toward sooner gains)

For every cell and each of the 9 moves (labelers.plan.MOVES order, stay first): `final`, the best
final true-identity score reachable after the move with `steps - 1` moves left (unsmoothed; an
undetected view scores 0); `soon`, the sum of the best scores reachable after 0 .. steps - 1
further moves (higher = the gain comes sooner); `best`, the exact plan's first move (highest
final, then soonest, then stay). Many moves tie on `final` (the same best cell is within reach);
`best` and the value's `soon_weight` break those ties toward sooner gains and staying.

Targets a trial net learns (training.trial.fit):
  move   the exact plan's first move, one of 9 classes (cross-entropy); a net that reads `left` learns the
         first move with that many moves to go (best_by_left)
  value  the 9 move values, as advantages over the best (smooth L1); the policy acts on the argmax
  rank   the 9 move values as a ranking: cross-entropy with softmax(value / temperature), argmax acts
         (temperature -> 0 is `move` with exact ties shared)
  axes   per axis, the exact plan labels (the `plan` rule unsmoothed, margin 0): two 3-class heads
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from labelers.plan import best_move, move_keys, plan_labels, reachable
from labelers.spec import load_spec

TARGETS = ("move", "value", "rank", "axes")
VALUE_SCALE = 10.0  # advantages are regressed x 10: a gap of 0.1 in score is 1


@dataclass(frozen=True)
class MoveValues:
    final: np.ndarray  # (S, rows, cols, 9)
    soon: np.ndarray  # (S, rows, cols, 9)
    best: np.ndarray  # (S, rows, cols) int64 index into MOVES
    steps: int

    @classmethod
    def of(cls, score: np.ndarray, steps: int = 10) -> "MoveValues":
        final, soon = move_keys(reachable(score, steps - 1), steps)
        return cls(final, soon, best_move(final, soon), steps)

    def value(self, soon_weight: float) -> np.ndarray:
        """(S, rows, cols, 9): final + soon_weight x the mean best score along the way (ties toward sooner gains)."""
        return self.final + soon_weight * self.soon / self.steps


def best_by_left(score: np.ndarray, steps: int = 10) -> np.ndarray:
    """(steps + 1, S, rows, cols) int64: row k is the exact plan's first move (index into MOVES) with k moves to go
    (row 0, nothing left to decide: stay). What a net that reads `left` learns; row `steps` is MoveValues.best."""
    values = reachable(score, steps - 1)
    out = np.zeros((steps + 1,) + score.shape, np.int64)
    for left in range(1, steps + 1):
        out[left] = best_move(*move_keys(values, left))
    return out


EXACT_PLAN_SPEC = Path(__file__).resolve().parents[2] / "configs" / "labels" / "plan_exact.toml"


def axes_labels(score: np.ndarray, steps: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """(S, rows, cols, 3) h and v: the exact plan label spec (configs/labels/plan_exact.toml) over `steps` moves."""
    spec = load_spec(EXACT_PLAN_SPEC)
    return plan_labels(score, replace(spec, horizon=steps))
