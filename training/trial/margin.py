"""The last move's stay margin: on an episode's final move, stay unless another move's output beats stay's by more than it.

    from training.trial.margin import tune_last_margin, with_stay_margin
    tuned = tune_last_margin(net, inputs, train, 10, moves_on(net, inputs, train, 10))   # {"margin": 1.0, "curve": {"0": 0.9312, ...}, ...}
    moves = decide(net, with_stay_margin(out, tuned["margin"]))

A last move cannot be undone: one onto a cell where the face is lost scores 0 however small the
gain it was aiming for, so a net that is nearly as sure of staying as of moving should stay.
The margin is added to stay's output (a logit of the `move` target, a value of `value` and
`rank`) for a net that reads `left`, where one move is left. It is tuned on the train grids,
never on the val grids the replay reports: the net's own walks from every detected interior
start, one per margin of MARGINS, and the smallest margin with the best mean final score wins.
trial.pt stores it; replay, live episodes and the env all decide with it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from labelers.plan import MOVES
from training.offline.walks import starts, walk
from training.trial.net import Inputs, TrialNet, decide
from training.trial.replay import table_policy

MARGINS = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)  # in the net's output units: logits of `move`, values of `value`
STAY = int(np.flatnonzero((MOVES == 0).all(1))[0])  # index of (0, 0) among the 9 moves
TUNE_BORDER = 3  # the starts the margin is tuned on: detected cells at least this far from every edge, as replay's


def tunable(net: TrialNet) -> bool:
    """Whether a margin applies: the net reads `left` and scores the 9 moves (not the per-axis `axes` target)."""
    return bool(net.args.reads_left) and net.args.target != "axes"


def with_stay_margin(out: torch.Tensor, margin: float) -> torch.Tensor:
    """The net's (B, 9) outputs with `margin` added to stay's."""
    if not margin:
        return out
    out = out.float().clone()
    out[:, STAY] += margin
    return out


@torch.no_grad()
def last_outputs(net: TrialNet, inputs: Inputs, data, batch: int = 1024) -> np.ndarray:
    """(N, 9) the net's outputs on every cached sample of a split with one move left."""
    net.eval()
    n = len(data.s)
    out = np.zeros((n, net.args.outputs), np.float32)
    for first in range(0, n, batch):
        images, features, order = data.batch(np.arange(first, min(first + batch, n)), inputs, np.ones(n, np.int64))
        out[order] = net.decide_on(net.look(images), inputs.with_left(features, 1)).float().numpy()
    return out


def tune_last_margin(net: TrialNet, inputs: Inputs, data, steps: int, moves: np.ndarray) -> dict:
    """The margin of MARGINS with the best mean final score of the net's walks over `data`'s grids (the train split),
    smallest first on ties; `moves`: the net's (steps + 1, N, 2) moves on `data` without a margin (fit.moves_on)."""
    if not tunable(net):
        return {"margin": 0.0, "curve": {}, "walks": 0}
    base = moves
    last = torch.from_numpy(last_outputs(net, inputs, data))
    grids = dataclasses.replace(data.grids, border=TUNE_BORDER)
    start = starts(grids, "interior")
    start = start[grids.detected[start[:, 0], start[:, 1], start[:, 2]]]
    curve = {}
    for margin in MARGINS:
        table = base.copy()
        table[1] = decide(net, with_stay_margin(last, margin))
        final = walk(grids, start, table_policy(data, table, data.acting), steps)["score"][:, -1]
        curve[f"{margin:g}"] = round(float(final.mean()), 6)
    best = max(curve.values())
    margin = next(m for m in MARGINS if curve[f"{m:g}"] == best)
    return {"margin": float(margin), "curve": curve, "walks": int(len(start))}
