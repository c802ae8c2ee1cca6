"""Exact multi-step plans on score grids: the best final score an H-step walk can reach, and its first move.

    from labelers.plan import reachable, move_values, plan_labels
    values = reachable(grids, steps=10)        # (steps + 1, N, rows, cols): values[k] = best score k moves away
    q = move_values(values[9])                 # (N, rows, cols, 9): best score 9 moves after each first move
    final, soon = move_keys(values, left=10)   # per first move: its best final score, and how soon it gets there
    first = best_move(final, soon)             # (N, rows, cols) index into MOVES: the exact plan's first move
    h, v = plan_labels(scores, spec)           # (N, rows, cols, 3) each: the `plan` label rule (docs/method.md §3)

The walker's rules are the replay's: each step moves at most one cell per axis, a move off
the grid is blocked on that axis, staying is a move. So the best final score k moves away is
the maximum over the clipped 3x3 neighbourhood of the best score k - 1 moves away (dynamic
programming); every walk of any length <= k can be padded with stays, so values[k] is the
maximum over the cells within Chebyshev distance k, clipped to the grid.
"""

from __future__ import annotations

import numpy as np

MOVES = np.array([(dh, dv) for dv in (0, -1, 1) for dh in (0, -1, 1)])  # (dh, dv); stay first: ties keep the walker still
STAY = 0  # index of (0, 0) in MOVES


def shifted(grids: np.ndarray, dh: int, dv: int) -> np.ndarray:
    """out[..., y, x] = grids[..., clip(y + dv), clip(x + dh)]: the value one move away, blocked at the edges."""
    rows, cols = grids.shape[-2:]
    ys = np.clip(np.arange(rows) + dv, 0, rows - 1)
    xs = np.clip(np.arange(cols) + dh, 0, cols - 1)
    return grids[..., ys, :][..., :, xs]


def move_values(values: np.ndarray) -> np.ndarray:
    """(..., rows, cols, 9): `values` after each of the 9 moves, in MOVES order."""
    return np.stack([shifted(values, int(dh), int(dv)) for dh, dv in MOVES], axis=-1)


def reachable(grids: np.ndarray, steps: int) -> np.ndarray:
    """(steps + 1, ...) best final score of a walk of k moves from each cell, k = 0 .. steps (grids: (..., rows, cols))."""
    out = np.empty((steps + 1,) + grids.shape, dtype=np.float64)
    out[0] = grids
    for k in range(1, steps + 1):
        out[k] = move_values(out[k - 1]).max(axis=-1)
    return out


def smooth_grid(scores: np.ndarray, width: int) -> np.ndarray:
    """Centred width x width moving mean over the available cells (NaN = missing); no cell available -> NaN."""
    half = width // 2
    valid = ~np.isnan(scores)
    values = np.where(valid, scores, 0.0)
    total = np.zeros_like(values)
    count = np.zeros(values.shape, dtype=np.int64)
    rows, cols = scores.shape[-2:]
    padded_values = np.pad(values, [(0, 0)] * (values.ndim - 2) + [(half, half), (half, half)])
    padded_valid = np.pad(valid, [(0, 0)] * (values.ndim - 2) + [(half, half), (half, half)])
    for dy in range(-half, half + 1):  # fixed order: the reference sums in the same one
        for dx in range(-half, half + 1):
            total += padded_values[..., half + dy:half + dy + rows, half + dx:half + dx + cols]
            count += padded_valid[..., half + dy:half + dy + rows, half + dx:half + dx + cols]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _axis_keys(final: np.ndarray, soon: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Per move -1, 0, +1 on one axis (axis -1: dh, -2: dv of the (..., 3, 3) move arrays), the best 2-d
    move's (final, soon): the highest final score, and among those the highest `soon`."""
    best_final = final.max(axis=axis, keepdims=True)
    soon = np.where(final == best_final, soon, -np.inf)
    order = [1, 0, 2]  # index of move -1, 0, +1 in MOVES' (0, -1, 1)
    return best_final.squeeze(axis)[..., order], soon.max(axis=axis)[..., order]


def axis_probabilities(final: np.ndarray, soon: np.ndarray, margin: float) -> np.ndarray:
    """(..., 3) keys of the moves -1, 0, +1 on one axis -> label over [negative, none, positive].

    A move is near-optimal when its final score is within `margin` of the best. Among those, staying
    within `margin` of the best `soon` -> none; else each near-optimal outer move within `margin` of the
    best `soon` gets weight 1 - shortfall / margin (margin 0: exact ties share), normalised."""
    admissible = final >= final.max(axis=-1, keepdims=True) - margin
    soon = np.where(admissible, soon, -np.inf)
    shortfall = soon.max(axis=-1, keepdims=True) - soon
    if margin > 0:
        weight = np.clip(1.0 - shortfall / margin, 0.0, None)
    else:
        weight = (shortfall <= 0).astype(np.float64)
    weight[..., 1] = 0.0
    total = weight.sum(axis=-1, keepdims=True)
    labels = weight / np.where(total > 0, total, 1.0)
    stay = (shortfall[..., 1] <= margin) | (total[..., 0] <= 0)
    labels[stay] = (0.0, 1.0, 0.0)
    return labels


def plan_labels(scores: np.ndarray, spec) -> tuple[np.ndarray, np.ndarray]:
    """The `plan` rule: per cell and axis, the first move of an optimal `spec.horizon`-step walk on the
    smoothed score grid (a lost face scores 0), as [negative, none, positive] with near-ties soft.

    Staying often keeps the optimum reachable, and a policy asked again next step would then stay
    forever; so among first moves whose walks end within the margin of the best, the one whose
    walks get there soonest wins (`soon`: the sum over budgets k < horizon of the best score
    k moves later, which a step towards a better cell raises by the difference)."""
    grids = np.where(np.isnan(scores), 0.0, scores) if spec.missing == "zero" else scores
    smoothed = np.nan_to_num(smooth_grid(grids, spec.smoothing))  # nothing detected around a cell: it scores 0
    values = move_values(reachable(smoothed, spec.horizon - 1))  # (horizon, N, rows, cols, 9)
    final = values[-1].reshape(values.shape[1:-1] + (3, 3))  # [..., dv index, dh index], MOVES order
    soon = values.sum(axis=0).reshape(final.shape)
    horizontal = axis_probabilities(*_axis_keys(final, soon, -2), spec.margin)
    vertical = axis_probabilities(*_axis_keys(final, soon, -1), spec.margin)
    return horizontal, vertical


def move_keys(values: np.ndarray, left: int) -> tuple[np.ndarray, np.ndarray]:
    """(final, soon), each (..., rows, cols, 9) in MOVES order, of every first move from every cell with `left`
    moves to go, from `reachable` values (at least `left` + 1 budgets): `final`, the best final score after the
    move; `soon`, the sum over budgets 0 .. left - 1 of the best score that many moves after it (higher = sooner)."""
    after = np.stack([move_values(values[k]) for k in range(left)])
    return after[-1], after.sum(axis=0)


def best_move(final: np.ndarray, soon: np.ndarray) -> np.ndarray:
    """(...,) index into MOVES of the best first move: the highest final score, then the highest `soon`,
    then the first in MOVES order (stay first). The one tie rule of every exact plan."""
    soon = np.where(final == final.max(axis=-1, keepdims=True), soon, -np.inf)
    return np.argmax(soon, axis=-1)


def optimal_moves(values: np.ndarray, s: np.ndarray, y: np.ndarray, x: np.ndarray, left: int) -> np.ndarray:
    """(W, 2) first moves of optimal walks with `left` moves to go, from cells (s, y, x) of grids whose
    `reachable` values are `values` (at least `left` + 1 budgets). Among moves whose walks end equally
    high, the one whose walks get there soonest (the highest sum over the shorter budgets), then the
    first in MOVES order (stay first)."""
    rows, cols = values.shape[-2:]
    ny = np.clip(y[:, None] + MOVES[None, :, 1], 0, rows - 1)
    nx = np.clip(x[:, None] + MOVES[None, :, 0], 0, cols - 1)
    after = values[:left][:, s[:, None], ny, nx]  # (left, W, 9): budgets 0 .. left - 1 after the move
    return MOVES[best_move(after[-1], after.sum(axis=0))]


def best_walks(grids: np.ndarray, start: np.ndarray, steps: int) -> dict[str, np.ndarray]:
    """The optimal walk of `steps` moves from each start (W, 3: grid row, gy, gx) of (N, rows, cols) grids:
    {"gx", "gy": (W, steps + 1) path, "final": (W,) its final score} (ties as in `optimal_moves`)."""
    values = reachable(grids, steps)
    rows, cols = grids.shape[1:]
    s, y, x = start[:, 0], start[:, 1].copy(), start[:, 2].copy()
    gx = np.zeros((len(s), steps + 1), np.int64)
    gy = np.zeros_like(gx)
    for step in range(steps + 1):
        gx[:, step], gy[:, step] = x, y
        if step < steps:
            move = optimal_moves(values, s, y, x, steps - step)
            x, y = np.clip(x + move[:, 0], 0, cols - 1), np.clip(y + move[:, 1], 0, rows - 1)
    return {"gx": gx, "gy": gy, "final": values[steps][s, start[:, 1], start[:, 2]]}
