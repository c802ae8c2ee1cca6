"""The last move's stay margin: on an episode's final move, stay unless another move's output beats stay's by more than it.

    from training.trial.margin import tune_last_margin
    tuned = tune_last_margin(net, train, 10, outputs_on(net, inputs, train, 10))   # {"margin": 1.0, "curve": {"0": 0.9312, ...}, ...}
    policy = net_policy(train, net, outputs, tuned["margin"])                   # training.trial.replay

A last move cannot be undone: one onto a cell where the face is lost scores 0 however small the
gain it was aiming for, so a net that is nearly as sure of staying as of moving should stay.
The margin is added to stay's output (a logit of the `move` target, a value of `value` and
`rank`; training.trial.net.with_stay_margin) for a net that reads `left`, where one move is left.
It is tuned on the train grids, never on the val grids the replay reports: the net's own walks
from every detected interior start, one per margin of MARGINS, and the smallest margin with the
best mean final score wins. On the cells it was fitted on a net is rarely wrong with one move left,
so `--margin-holdout N` leaves N train scenes out of the fit and tunes on their grids alone.
trial.pt stores it; replay, live episodes and the env all decide with it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from training.offline.walks import starts, walk
from training.trial.net import TrialNet
from training.trial.replay import net_policy

MARGINS = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)  # in the net's output units: logits of `move`, values of `value`
TUNE_BORDER = 3  # the starts the margin is tuned on: detected cells at least this far from every edge, as replay's


def tune_last_margin(net: TrialNet, data, steps: int, outputs: np.ndarray, scenes: np.ndarray | None = None,
                     avoid_lost: bool = False) -> dict:
    """The margin of MARGINS with the best mean final score of the net's walks over `data`'s grids (the train split),
    smallest first on ties; `outputs`: the net's raw outputs on `data` (training.trial.fit.outputs_on); `scenes`: walk
    from these grid rows only (the held-out scenes), else from every grid; `avoid_lost`: walks that remember lost faces."""
    if not net.args.takes_last_margin:
        return {"margin": 0.0, "curve": {}, "walks": 0}
    grids = dataclasses.replace(data.grids, border=TUNE_BORDER)
    start = starts(grids, "interior")
    start = start[grids.detected[start[:, 0], start[:, 1], start[:, 2]]]
    if scenes is not None:
        start = start[np.isin(start[:, 0], scenes)]
    curve = {}
    for margin in MARGINS:
        policy = net_policy(data, net, outputs, margin, avoid_lost)
        curve[f"{margin:g}"] = round(float(walk(grids, start, policy, steps)["score"][:, -1].mean()), 6)
    best = max(curve.values())
    margin = next(m for m in MARGINS if curve[f"{m:g}"] == best)
    return {"margin": float(margin), "curve": curve, "walks": int(len(start)),
            **({"held_out_scenes": int(len(scenes))} if scenes is not None else {})}
