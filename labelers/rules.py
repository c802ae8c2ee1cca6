"""The formulas of docs/method.md §3, vectorised over many 1-d score series at once.

    from labelers.rules import smooth, RULES
    smoothed = smooth(series, width=3)          # (B, n), NaN = missing
    labels = RULES[spec.rule](smoothed, spec)   # (B, n, 3) in class order [negative, none, positive]

Each rule works along the last axis; the engine feeds rows for the horizontal axis and
columns for the vertical axis, so both axes share this one implementation. Sums run
in a fixed order (window offsets ascending) so that the per-cell oracle in
`labelers.reference` reproduces every value bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from core.registry import Registry

NEGATIVE, NONE, POSITIVE = 0, 1, 2


def normal_pdf(x: float) -> float:
    return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


def normal_cdf(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def _padded(series: np.ndarray, pad: int, fill: float) -> np.ndarray:
    out = np.full((series.shape[0], series.shape[1] + 2 * pad), fill)
    out[:, pad:pad + series.shape[1]] = series
    return out


def _window(padded: np.ndarray, pad: int, n: int, offset: int) -> np.ndarray:
    """View with out[:, i] = series[:, i + offset] (the pad value outside the series)."""
    return padded[:, pad + offset:pad + offset + n]


def smooth(series: np.ndarray, width: int) -> np.ndarray:
    """Centred moving mean over the available neighbours; all missing -> NaN."""
    half, n = width // 2, series.shape[1]
    valid = _padded(~np.isnan(series), half, False).astype(bool)
    values = _padded(np.nan_to_num(series), half, 0.0)
    total = np.zeros_like(series)
    count = np.zeros(series.shape, dtype=np.int64)
    for offset in range(-half, half + 1):
        total += _window(values, half, n, offset)
        count += _window(valid, half, n, offset)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _one_hot(classes: np.ndarray) -> np.ndarray:
    out = np.zeros(classes.shape + (3,), dtype=np.float32)
    np.put_along_axis(out, classes[..., None], 1.0, axis=-1)
    return out


def derivative(smoothed: np.ndarray, spec) -> np.ndarray:
    """d = s[i] - s[i-1]; |d| <= t or missing -> none."""
    d = smoothed - _window(_padded(smoothed, 1, np.nan), 1, smoothed.shape[1], -1)
    classes = np.full(d.shape, NONE)
    classes[d > spec.threshold] = POSITIVE
    classes[d < -spec.threshold] = NEGATIVE
    return _one_hot(classes)


def _trapezoid(z: np.ndarray, start: int, steps: int) -> np.ndarray:
    """Sum over k < steps of (z[i+start+k] + z[i+start+k+1]) / 2, zero outside the series."""
    pad, n = steps + 1, z.shape[1]
    padded = _padded(z, pad, 0.0)
    area = np.zeros_like(z)
    for k in range(steps):
        area += (_window(padded, pad, n, start + k) + _window(padded, pad, n, start + k + 1)) / 2.0
    return area


def integral_ratio(smoothed: np.ndarray, spec) -> np.ndarray:
    """IR = area(s[i..i+w]) / area(s[i-w..i]); both 0 -> 1, before 0 -> inf; |IR - 1| <= t -> none."""
    z = np.nan_to_num(smoothed)
    before = _trapezoid(z, -spec.window, spec.window)
    after = _trapezoid(z, 0, spec.window)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(before > 0, after / np.where(before > 0, before, 1.0), np.where(after > 0, np.inf, 1.0))
    classes = np.where(np.abs(ratio - 1.0) <= spec.threshold, NONE, np.where(ratio < 1.0, NEGATIVE, POSITIVE))
    return _one_hot(classes)


def gaussian_weights(w_before: int, w_after: int, sigma: float) -> list[float]:
    """g[k] = phi(k / sigma) / sigma for offsets k = -w_before .. w_after."""
    return [normal_pdf(k / sigma) / sigma for k in range(-w_before, w_after + 1)]


def correction(w_side: int, window: int, sigma: float) -> float:
    """0.5 / (0.5 - tail), tail = Phi(-w/sigma), for a side cut short; 1 for a full side."""
    if w_side >= window:
        return 1.0
    if w_side == 0:
        return 0.0  # no steps on this side: its area is 0 whatever the factor
    return 0.5 / (0.5 - normal_cdf(-w_side / sigma))


def _soft(before: np.ndarray, after: np.ndarray, none_threshold: float) -> np.ndarray:
    total = before + after
    with np.errstate(invalid="ignore", divide="ignore"):
        p_before = np.where(total > 0, before / np.where(total > 0, total, 1.0), 0.0)
        p_after = np.where(total > 0, after / np.where(total > 0, total, 1.0), 0.0)
    none = (total <= 0) | (np.abs(p_before - p_after) < none_threshold)
    labels = np.stack([p_before, np.zeros_like(p_before), p_after], axis=-1)
    labels[none] = (0.0, 1.0, 0.0)
    return labels


def _gaussian_sides(smoothed: np.ndarray, spec, symmetric: bool) -> tuple[np.ndarray, np.ndarray]:
    z = np.ascontiguousarray(np.nan_to_num(smoothed).T)  # (n, B): one position = one contiguous row
    n = z.shape[0]
    before, after = np.zeros_like(z), np.zeros_like(z)
    for i in range(n):
        w_b, w_a = min(spec.window, i), min(spec.window, n - 1 - i)
        if symmetric:
            w_b = w_a = min(w_b, w_a)
        g = gaussian_weights(w_b, w_a, spec.sigma)  # g[j] is the weight of offset j - w_b
        column = lambda offset: z[i + offset]  # noqa: E731
        b = np.zeros(z.shape[1])
        for k in range(w_b):
            b += (g[k] * column(k - w_b) + g[k + 1] * column(k + 1 - w_b)) / 2.0
        a = np.zeros(z.shape[1])
        for k in range(w_a):
            a += (g[w_b + k] * column(k) + g[w_b + k + 1] * column(k + 1)) / 2.0
        if not symmetric:
            b, a = b * correction(w_b, spec.window, spec.sigma), a * correction(w_a, spec.window, spec.sigma)
        before[i], after[i] = b, a
    return before.T, after.T


def symmetric(smoothed: np.ndarray, spec) -> np.ndarray:
    """Gaussian-weighted areas over w = min(window, i, n-1-i) steps each side, normalised."""
    return _soft(*_gaussian_sides(smoothed, spec, symmetric=True), spec.none_threshold)


def estimation_correction(smoothed: np.ndarray, spec) -> np.ndarray:
    """Like `symmetric`, each side with its own window; a short side is scaled by 0.5/(0.5 - tail)."""
    return _soft(*_gaussian_sides(smoothed, spec, symmetric=False), spec.none_threshold)


RULES: Registry = Registry("label rule", {
    "derivative": derivative,
    "integral_ratio": integral_ratio,
    "symmetric": symmetric,
    "estimation_correction": estimation_correction,
})
SOFT_RULES = ("symmetric", "estimation_correction")  # rules whose labels are soft probabilities (none_threshold applies)
