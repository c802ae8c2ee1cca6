"""Paired comparisons of policies that flew the same episodes (or walks): mean difference and a bootstrap interval.

    from core.stats import paired_difference, paired_rows
    d = paired_difference(final_a, final_b, seed=0)                  # {"mean", "low", "high", "n", "groups", ...}
    d = paired_difference(final_a, final_b, groups=scene_of_walk)     # resample whole scenes (walks of a scene are not independent)
    rows = paired_rows(finals, seed=0)                                # each policy against stay, parallax and the oracle

The interval is the percentile bootstrap of the mean paired difference: resample the groups
(episodes, or scenes) with replacement `resamples` times from `seed`, take the 2.5 and
97.5 percentiles. Paired, because the policies' difference on the same episode varies far less
than their scores across episodes.
"""

from __future__ import annotations

import numpy as np

RESAMPLES = 10_000
LEVEL = 0.95
REFERENCES = ("stay", "parallax", "oracle")  # every policy is compared with these, where they flew
_CHUNK_CELLS = 2_000_000  # resample indices drawn at a time (memory bound)


def paired_difference(a: np.ndarray, b: np.ndarray, groups: np.ndarray | None = None, seed: int = 0,
                      resamples: int = RESAMPLES, level: float = LEVEL) -> dict:
    """Mean of a - b (paired by position) and its bootstrap interval, resampling `groups` (default: each pair)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape or a.ndim != 1 or not len(a):
        raise ValueError(f"paired_difference needs two equal-length, non-empty 1-d arrays; got {a.shape} and {b.shape}")
    difference = a - b
    if groups is None:
        sums, counts = difference, np.ones_like(difference)
    else:
        _, index = np.unique(np.asarray(groups), return_inverse=True)
        sums, counts = np.bincount(index, difference), np.bincount(index).astype(np.float64)
    rng = np.random.default_rng(seed)
    n = len(sums)
    means = np.empty(resamples)
    chunk = max(1, _CHUNK_CELLS // n)
    for first in range(0, resamples, chunk):
        pick = rng.integers(0, n, (min(chunk, resamples - first), n))
        means[first:first + len(pick)] = sums[pick].sum(axis=1) / counts[pick].sum(axis=1)
    low, high = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return {"mean": float(difference.mean()), "low": float(low), "high": float(high), "n": int(len(a)), "groups": int(n),
            "resamples": resamples, "level": level, "seed": seed}


def paired_rows(finals: dict[str, np.ndarray], groups: np.ndarray | None = None, seed: int = 0,
                references: dict[str, str] | None = None) -> dict[str, dict[str, dict]]:
    """{policy: {reference: paired_difference(policy, reference)}} for every policy and every reference that
    flew (`references`: {label: policy name}, default stay, parallax, oracle by their own names)."""
    references = references or {name: name for name in REFERENCES}
    out = {}
    for name, final in finals.items():
        out[name] = {label: paired_difference(final, finals[ref], groups, seed)
                     for label, ref in references.items() if ref in finals and ref != name}
    return out


def interval_text(d: dict | None, scale: float = 100.0) -> str:
    """'+1.23 [+0.45, +2.01]' (points), or '-' without a comparison."""
    if not d:
        return "-"
    return f"{scale * d['mean']:+.2f} [{scale * d['low']:+.2f}, {scale * d['high']:+.2f}]"


def paired_markdown(rows: dict[str, dict[str, dict]], unit: str, labels: dict[str, str] | None = None) -> list[str]:
    """Markdown lines of a paired table: one row per policy, one column per reference (`labels`: reference ->
    the policy name shown, default the references' own names)."""
    labels = labels or {name: name for name in REFERENCES}
    columns = [label for label in labels if any(label in by_ref for by_ref in rows.values())]
    if not columns:
        return []
    lines = ["| policy | " + " | ".join(f"− {labels[c]} (pts, 95 % CI)" for c in columns) + " |", "|---|" + "---|" * len(columns)]
    for name, by_ref in rows.items():
        lines.append(f"| {name} | " + " | ".join(interval_text(by_ref.get(c)) for c in columns) + " |")
    any_d = next(d for by_ref in rows.values() for d in by_ref.values())
    return lines + ["", f"Mean paired difference of the final score; percentile bootstrap over {unit} "
                        f"({any_d['resamples']} resamples, seed {any_d['seed']}). An interval above 0 means the policy ends higher."]
