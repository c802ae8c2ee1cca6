"""Apply label specs to the score grids of all scenes at once.

    from labelers.engine import score_grids, label_grids, label_table
    grids = score_grids(scores_table)                 # ScoreGrids: (N, rows, cols) scores, NaN = not detected
    h, v, mask = label_grids(grids.scores, spec)      # (N, rows, cols, 3) each, and the labelled cells
    table = label_table(grids, {"ds": spec, ...})     # one row per labelled cell, one struct column per spec

Horizontal labels run along rows (gx), vertical labels along columns (gy); both call
the same rule on a transposed view, never a copy of the formula.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from core.errors import UserError
from core.registry import Registry
from labelers.plan import plan_labels
from labelers.rules import RULES, smooth
from labelers.spec import LabelSpec
from schemas.samples import sample_key
from schemas.tables import cell_grids, label_spec_table


class LabelError(UserError, ValueError):
    """The scores cannot be labelled as asked (the message says why and the fix)."""


@dataclass(frozen=True)
class ScoreGrids:
    scene_ids: np.ndarray  # (N,)
    scores: np.ndarray  # (N, rows, cols) float64, NaN where no face was detected


def score_grids(scores: pa.Table) -> ScoreGrids:
    """Pivot a scores table (one row per cell) into dense per-scene grids."""
    value = scores.column("score").to_numpy(zero_copy_only=False).astype(np.float64)  # nulls -> NaN
    detected = scores.column("detected").to_numpy(zero_copy_only=False).astype(bool)
    value[~detected] = np.nan
    scene_ids, grids = cell_grids(scores, {"score": value}, LabelError, "scores")
    return ScoreGrids(scene_ids, grids["score"])


def _axis_labels(grids: np.ndarray, spec: LabelSpec, axis: str, cache: dict) -> np.ndarray:
    """Labels along the last axis of (N, A, n) grids -> (N, A, n, 3)."""
    n_scenes, lines, n = grids.shape
    key = (axis, spec.missing, spec.smoothing)  # specs that smooth alike share the smoothed series
    if key not in cache:
        cache[key] = smooth(grids.reshape(n_scenes * lines, n), spec.smoothing)
    labels = RULES[spec.rule](cache[key], spec)
    return labels.reshape(n_scenes, lines, n, 3)


def _along_axes(scores: np.ndarray, spec: LabelSpec, cache: dict) -> tuple[np.ndarray, np.ndarray]:
    """A thesis rule (labelers/rules.py) applied along every row (h) and every column (v) of the grids."""
    grids = np.where(~np.isnan(scores), scores, 0.0) if spec.missing == "zero" else scores
    horizontal = _axis_labels(grids, spec, "h", cache)
    return horizontal, _axis_labels(grids.transpose(0, 2, 1), spec, "v", cache).transpose(0, 2, 1, 3)


# how each rule labels (N, rows, cols) grids -> (h, v): along the axes, or over the whole grid (the exact plan)
GRID_RULES: Registry = Registry("label rule", {**{name: _along_axes for name in RULES},
                                               "plan": lambda scores, spec, cache: plan_labels(scores, spec)})


def label_grids(scores: np.ndarray, spec: LabelSpec, cache: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(horizontal, vertical, mask) for (N, rows, cols) score grids under one spec.

    Pass the same `cache` dict for several specs over the same `scores` to smooth once."""
    cache = {} if cache is None else cache
    detected = ~np.isnan(scores)
    horizontal, vertical = GRID_RULES[spec.rule](scores, spec, cache)
    rows, cols = scores.shape[1:]
    b = spec.border
    inside = np.zeros((rows, cols), dtype=bool)
    inside[b:rows - b, b:cols - b] = True
    labelled = np.ones_like(detected) if spec.label_undetected else detected
    return horizontal.astype(np.float32), vertical.astype(np.float32), labelled & inside[None]


def label_table(grids: ScoreGrids, specs: dict[str, LabelSpec]) -> pa.Table:
    """One row per cell labelled by any spec; a column is null where its own spec does not label."""
    cache: dict = {}
    results = {name: label_grids(grids.scores, spec, cache) for name, spec in specs.items()}
    union = np.zeros(grids.scores.shape, dtype=bool)
    for _, _, mask in results.values():
        union |= mask
    s, gy, gx = np.nonzero(union)  # row-major: scene, then gy, then gx
    scene_ids = grids.scene_ids[s]
    columns = cell_key_columns(scene_ids, gy, gx)
    for name, (h, v, mask) in results.items():
        columns[name] = _struct_column(h[s, gy, gx], v[s, gy, gx], mask[s, gy, gx])
    table = pa.table(columns)
    spec = label_spec_table(list(specs))
    return table.cast(spec.schema)


def cell_key_columns(scene_ids: np.ndarray, gy: np.ndarray, gx: np.ndarray) -> dict[str, pa.Array]:
    """The key columns (scene_id, gx, gy, key) of labels.parquet for the given cells."""
    return {
        "scene_id": pa.array(scene_ids, pa.int32()),
        "gx": pa.array(gx, pa.int8()),
        "gy": pa.array(gy, pa.int8()),
        "key": pa.array([sample_key(int(a), int(b), int(c)) for a, b, c in zip(scene_ids, gy, gx)], pa.string()),
    }


def _struct_column(h: np.ndarray, v: np.ndarray, valid: np.ndarray) -> pa.Array:
    vec = pa.list_(pa.float32(), 3)
    h_arr = pa.FixedSizeListArray.from_arrays(pa.array(h.reshape(-1), pa.float32()), 3)
    v_arr = pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1), pa.float32()), 3)
    return pa.StructArray.from_arrays([h_arr.cast(vec), v_arr.cast(vec)], names=["h", "v"], mask=pa.array(~valid))
