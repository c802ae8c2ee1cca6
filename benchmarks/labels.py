"""Label engine benchmark: all four methods x both axes on >= 300,000 cells, vs the per-cell oracle.

    python -m benchmarks.labels                    # writes benchmarks/results/labels.json
    python -m benchmarks.labels --scenes 750 --oracle-scenes 8

Synthetic score grids (smooth random fields with holes) stand in for a sweep. The
vectorised engine and the straightforward per-cell reference (`labelers.reference`)
run in the same process on the same grids; the oracle runs on a subset and its
per-cell cost is compared with the engine's, and both must agree exactly there.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from benchmarks.results import RESULTS, write_result  # noqa: E402
from labelers.engine import label_grids  # noqa: E402
from labelers.reference import labelled, reference_labels  # noqa: E402
from labelers.spec import builtin_specs  # noqa: E402


def synthetic_grids(scenes: int, side: int, seed: int = 0) -> np.ndarray:
    """Smooth score surfaces in [0.3, 1] with an undetected blob per scene."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:side, 0:side] / (side - 1)
    cx, cy, width = (rng.uniform(size=(scenes, 1, 1)) for _ in range(3))
    base = 0.95 - 0.6 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (0.05 + 0.2 * width))
    grids = np.clip(base + 0.03 * rng.normal(size=(scenes, side, side)), 0.0, 1.0)
    grids[base < 0.55] = np.nan  # heavy occlusion: no detection
    return grids


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=750, help="synthetic scenes of 20x20 cells (default: %(default)s = 300,000 cells)")
    parser.add_argument("--oracle-scenes", type=int, default=8, help="scenes the per-cell oracle runs on (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=RESULTS / "labels.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)

    specs = builtin_specs()
    grids = synthetic_grids(args.scenes, 20)
    cells = grids.size
    label_grids(grids[:2], specs["ds"])  # warm-up (imports, allocations)
    timings = []
    for _ in range(3):  # best of 3: the box is shared and noisy
        start = time.perf_counter()
        cache: dict = {}  # smoothing shared by the specs, as label_table does
        results = {name: label_grids(grids, spec, cache) for name, spec in specs.items()}
        timings.append(time.perf_counter() - start)
    engine_seconds = min(timings)

    subset = grids[: args.oracle_scenes]
    engine_subset = {name: label_grids(subset, spec) for name, spec in specs.items()}
    mismatches, compared = 0, 0
    start = time.perf_counter()
    for s in range(len(subset)):
        as_lists = [[None if np.isnan(v) else float(v) for v in row] for row in subset[s]]
        for name, spec in specs.items():
            h, v, mask = engine_subset[name]
            for gy in range(20):
                for gx in range(20):
                    inside = labelled(as_lists, spec, gy, gx)
                    if inside != bool(mask[s, gy, gx]):
                        mismatches += 1
                    if not inside:
                        continue
                    rh, rv = reference_labels(as_lists, spec, gy, gx)
                    compared += 1
                    if h[s, gy, gx].tolist() != np.float32(rh).tolist() or v[s, gy, gx].tolist() != np.float32(rv).tolist():
                        mismatches += 1
    oracle_seconds = time.perf_counter() - start
    oracle_cells = subset.size
    engine_per_cell = engine_seconds / cells
    oracle_per_cell = oracle_seconds / oracle_cells
    result = {
        "benchmark": "labels",
        "cells": int(cells),
        "labelled_cells": {name: int(r[2].sum()) for name, r in results.items()},
        "engine_seconds_all_methods_both_axes": round(engine_seconds, 3),
        "engine_goal_seconds": 2.0,
        "oracle_cells": int(oracle_cells),
        "oracle_seconds": round(oracle_seconds, 3),
        "speedup_per_cell": round(oracle_per_cell / engine_per_cell, 1),
        "speedup_goal": ">= 100",
        "oracle_labels_compared": compared,
        "oracle_mismatches": mismatches,
        "agree_exactly": mismatches == 0,
    }
    write_result(result, args.out)
    return 0 if mismatches == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
