"""Per-cell reference implementation of the label formulas: the oracle for tests and benchmarks.

    from labelers.reference import reference_labels
    h, v = reference_labels(grid, spec, gy, gx)      # plain Python, one cell at a time

Written straight from docs/method.md §3 with loops and scalars, independent of the
vectorised engine (it shares only the scalar Gaussian helpers). Never used on the
main path: it is ~1000x slower.
"""

from __future__ import annotations

import itertools
import math

from labelers.rules import correction, normal_pdf


def _series(grid, spec, gy: int, gx: int, axis: str) -> list[float | None]:
    rows, cols = len(grid), len(grid[0])
    if axis == "h":
        raw = [grid[gy][x] for x in range(cols)]
    else:
        raw = [grid[y][gx] for y in range(rows)]
    out = []
    for value in raw:
        missing = value is None or (isinstance(value, float) and math.isnan(value))
        out.append((0.0 if spec.missing == "zero" else None) if missing else float(value))
    return out


def _smoothed(series: list[float | None], width: int) -> list[float | None]:
    half, n, out = width // 2, len(series), []
    for i in range(n):
        total, count = 0.0, 0
        for offset in range(-half, half + 1):
            j = i + offset
            if 0 <= j < n and series[j] is not None:
                total += series[j]
                count += 1
        out.append(total / count if count else None)
    return out


def _value(smoothed: list[float | None], j: int) -> float:
    """A smoothed value for integrals: missing or outside the series counts as 0."""
    return smoothed[j] if 0 <= j < len(smoothed) and smoothed[j] is not None else 0.0


def _hard(cls: int) -> list[float]:
    return [1.0 if k == cls else 0.0 for k in range(3)]


def _derivative(s, i, spec):
    if i == 0 or s[i] is None or s[i - 1] is None:
        return _hard(1)
    d = s[i] - s[i - 1]
    return _hard(2 if d > spec.threshold else 0 if d < -spec.threshold else 1)


def _integral_ratio(s, i, spec):
    w = spec.window
    before = sum((_value(s, i - w + k) + _value(s, i - w + k + 1)) / 2.0 for k in range(w))
    after = sum((_value(s, i + k) + _value(s, i + k + 1)) / 2.0 for k in range(w))
    ratio = after / before if before > 0 else (math.inf if after > 0 else 1.0)
    if abs(ratio - 1.0) <= spec.threshold:
        return _hard(1)
    return _hard(0 if ratio < 1.0 else 2)


def _gaussian(s, i, spec, symmetric: bool):
    n = len(s)
    w_before, w_after = min(spec.window, i), min(spec.window, n - 1 - i)
    if symmetric:
        w_before = w_after = min(w_before, w_after)

    def weighted(j: int) -> float:
        return normal_pdf((j - i) / spec.sigma) / spec.sigma * _value(s, j)

    before = 0.0
    for j in range(i - w_before, i):
        before += (weighted(j) + weighted(j + 1)) / 2.0
    after = 0.0
    for j in range(i, i + w_after):
        after += (weighted(j) + weighted(j + 1)) / 2.0
    if not symmetric:
        before *= correction(w_before, spec.window, spec.sigma)
        after *= correction(w_after, spec.window, spec.sigma)
    total = before + after
    if total <= 0:
        return [0.0, 1.0, 0.0]
    p_before, p_after = before / total, after / total
    if abs(p_before - p_after) < spec.none_threshold:
        return [0.0, 1.0, 0.0]
    return [p_before, 0.0, p_after]


def _label(s, i, spec):
    if spec.rule == "derivative":
        return _derivative(s, i, spec)
    if spec.rule == "integral_ratio":
        return _integral_ratio(s, i, spec)
    return _gaussian(s, i, spec, symmetric=spec.rule == "symmetric")


def reference_labels(grid, spec, gy: int, gx: int) -> tuple[list[float], list[float]]:
    """(horizontal, vertical) labels of one cell of a rows x cols grid (None/NaN = missing)."""
    horizontal = _label(_smoothed(_series(grid, spec, gy, gx, "h"), spec.smoothing), gx, spec)
    vertical = _label(_smoothed(_series(grid, spec, gy, gx, "v"), spec.smoothing), gy, spec)
    return horizontal, vertical


def labelled(grid, spec, gy: int, gx: int) -> bool:
    """Whether the cell gets a label: inside the border and detected."""
    rows, cols = len(grid), len(grid[0])
    b = spec.border
    value = grid[gy][gx]
    detected = value is not None and not (isinstance(value, float) and math.isnan(value))
    return detected and b <= gx < cols - b and b <= gy < rows - b


# ---- the plan rule, by brute force over every walk (labelers.plan computes it by dynamic programming)

PLAN_MOVES = [(dh, dv) for dv in (0, -1, 1) for dh in (0, -1, 1)]


def _plan_grid(grid, spec) -> list[list[float]]:
    """The smoothed grid the walker plans on: a width x width mean over available cells, missing -> 0."""
    rows, cols, half = len(grid), len(grid[0]), spec.smoothing // 2

    def available(y, x):
        value = grid[y][x]
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return 0.0 if spec.missing == "zero" else None
        return float(value)

    out = []
    for y in range(rows):
        line = []
        for x in range(cols):
            total, count = 0.0, 0
            for dy in range(-half, half + 1):
                for dx in range(-half, half + 1):
                    if 0 <= y + dy < rows and 0 <= x + dx < cols and available(y + dy, x + dx) is not None:
                        total += available(y + dy, x + dx)
                        count += 1
            line.append(total / count if count else 0.0)
        out.append(line)
    return out


def _step(y: int, x: int, move, rows: int, cols: int) -> tuple[int, int]:
    return min(max(y + move[1], 0), rows - 1), min(max(x + move[0], 0), cols - 1)


def best_final(plan, y: int, x: int, moves: int) -> float:
    """The best final value of every one of the 9**moves walks from (y, x), enumerated one by one."""
    rows, cols = len(plan), len(plan[0])
    best = -math.inf
    for walk in itertools.product(PLAN_MOVES, repeat=moves):
        cy, cx = y, x
        for move in walk:
            cy, cx = _step(cy, cx, move, rows, cols)
        best = max(best, plan[cy][cx])
    return best


def _plan_axis(keys: list[tuple[float, float]], margin: float) -> list[float]:
    """Keys (final, soon) of the moves -1, 0, +1 -> [negative, none, positive]."""
    top = max(k[0] for k in keys)
    soon = [k[1] if k[0] >= top - margin else -math.inf for k in keys]
    best = max(soon)
    weight = []
    for i, value in enumerate(soon):
        short = best - value
        weight.append(0.0 if i == 1 else (max(0.0, 1.0 - short / margin) if margin > 0 else float(short <= 0)))
    total = weight[0] + weight[2]
    if best - soon[1] <= margin or total <= 0:
        return [0.0, 1.0, 0.0]
    return [weight[0] / total, 0.0, weight[2] / total]


def reference_plan(grid, spec, gy: int, gx: int) -> tuple[list[float], list[float]]:
    """(horizontal, vertical) `plan` labels of one cell, from every walk of spec.horizon moves."""
    plan = _plan_grid(grid, spec)
    rows, cols = len(plan), len(plan[0])
    keys = {}
    for move in PLAN_MOVES:
        y, x = _step(gy, gx, move, rows, cols)
        finals = [best_final(plan, y, x, k) for k in range(spec.horizon)]
        keys[move] = (finals[-1], sum(finals))

    def axis(which: int) -> list[float]:
        out = []
        for d in (-1, 0, 1):
            mine = [keys[m] for m in PLAN_MOVES if m[which] == d]
            top = max(k[0] for k in mine)
            out.append((top, max(k[1] for k in mine if k[0] == top)))
        return _plan_axis(out, spec.margin)

    return axis(0), axis(1)
