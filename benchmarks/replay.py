"""Replay benchmark: vectorised walks vs a per-walk Python loop, same starts, same answers; the exact optimum.

    python -m benchmarks.replay --data /tmp/policy-data/policy/latest    # its val grids and ec labels
    python -m benchmarks.replay                                           # synthetic 150-scene grids

Times `training.offline.walks.walk` for every interior and centre start of the val grids with
the grid oracle and a table policy (the labels), and the same table walks done one walk
and one step at a time in Python; checks both give the same cells. Then the exact optimum:
`grid-optimal` walked from every start (dynamic programming, labelers/plan.py), against
enumerating every one of the 9**4 walks of 4 steps from the first 100 starts (same values).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.results import RESULTS, write_result
from labelers.reference import best_final
from training.offline.walks import GridOptimal, GridOracle, Grids, TablePolicy, label_policy, load_grids, optimum, starts, walk


def synthetic_grids(scenes: int = 150, size: int = 20, seed: int = 0) -> tuple[Grids, TablePolicy]:
    rng = np.random.default_rng(seed)
    score = rng.uniform(0.3, 0.95, (scenes, size, size))
    detected = rng.random((scenes, size, size)) < 0.6
    keys = np.full(score.shape, "", dtype=object)
    grids = Grids(np.arange(scenes), np.where(detected, score, 0.0), detected, detected, keys, 3, "val")
    moves = rng.integers(-1, 2, (2, scenes, size, size)).astype(np.int8)
    return grids, TablePolicy(moves[0], moves[1])


def python_walks(grids: Grids, start: np.ndarray, policy: TablePolicy, steps: int) -> np.ndarray:
    """(W, steps + 1, 2) cells of the table policy, one walk and one step at a time."""
    _, rows, cols = grids.shape
    out = np.zeros((len(start), steps + 1, 2), np.int64)
    for w, (s, y, x) in enumerate(start.tolist()):
        last = (0, 0)
        for step in range(steps + 1):
            out[w, step] = (x, y)
            if step == steps:
                break
            if not grids.detected[s, y, x]:
                move = (-last[0], -last[1])
            else:
                move = tuple(0 if m == -128 else int(m) for m in (policy.dh[s, y, x], policy.dv[s, y, x]))
            nx, ny = min(max(x + move[0], 0), cols - 1), min(max(y + move[1], 0), rows - 1)
            last, x, y = (nx - x, ny - y), nx, ny
    return out


def timed(fn, repeats: int = 3) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=None)
    parser.add_argument("--labels", default="ec")
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--out", type=Path, default=RESULTS / "replay.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    if args.data:
        from schemas.info import open_version

        version = open_version(args.data)
        grids = load_grids(version, "val")
        table, source = label_policy(version, grids, args.labels), f"{version.info.version} val, labels:{args.labels}"
    else:
        (grids, table), source = synthetic_grids(), "synthetic 150 x 20 x 20, random moves"
    start = np.concatenate([starts(grids, "interior"), starts(grids, "center")])
    oracle_s, _ = timed(lambda: walk(grids, start, GridOracle(), args.steps))
    table_s, walks = timed(lambda: walk(grids, start, table, args.steps))
    loop_s, loop = timed(lambda: python_walks(grids, start, table, args.steps), repeats=1)
    same = bool((loop[:, :, 0] == walks["gx"]).all() and (loop[:, :, 1] == walks["gy"]).all())
    optimal_s, optimal = timed(lambda: walk(grids, start, GridOptimal(), args.steps))
    reaches = bool(np.allclose(optimal["score"][:, -1], optimum(grids, start, args.steps)))
    few = start[:100]
    dp_s, dp = timed(lambda: optimum(grids, few, 4))
    brute_s, brute = timed(lambda: np.array([best_final(grids.score[s].tolist(), y, x, 4) for s, y, x in few.tolist()]), repeats=1)
    exact = bool(np.array_equal(dp, brute))
    write_result({"benchmark": "replay", "grids": source, "walks": int(len(start)), "steps": args.steps,
                  "grid_oracle_seconds": round(oracle_s, 4), "table_policy_seconds": round(table_s, 4),
                  "python_loop_seconds": round(loop_s, 3), "speedup_over_python_loop": round(loop_s / table_s, 1),
                  "same_cells": same, "grid_optimal_seconds": round(optimal_s, 4), "grid_optimal_reaches_optimum": reaches,
                  "optimum_dp_4_steps_100_starts_seconds": round(dp_s, 5), "brute_force_4_steps_100_starts_seconds": round(brute_s, 2),
                  "brute_force_equals_dp": exact}, args.out)
    return 0 if same and reaches and exact else 1


if __name__ == "__main__":
    raise SystemExit(main())
