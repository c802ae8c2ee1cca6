"""depth.png's zlib level (face.fast_png), side by side on the same sweep cells in one process.

    python -m benchmarks.depth_png                 # writes benchmarks/results/depth_png.json
    python -m benchmarks.depth_png --scenes 4

1. Sweep: scenes of configs/policy.toml (generated humans, every cell's crops stored, 20x20) run by
   one scene worker twice each, face.fast_png off and on in turn (same GL context, same cells).
   The samples must decode to the same pixels and carry the same face.jpg bytes; reported: the
   worker's encode and total milliseconds per cell, and the bytes per depth.png.
2. Levels: the depth crops of those samples encoded at zlib levels 1-6 (best of `--runs`, levels
   interleaved), milliseconds and bytes per crop.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import cv2
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from benchmarks.results import RESULTS, write_result  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.dataset import local_worker  # noqa: E402
from pipelines.sweep import plan_scenes  # noqa: E402
from schemas.samples import DEPTH, FACE, FAST_PNG_COMPRESSION, PNG_COMPRESSION, decode_depth  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def sweep_side_by_side(scenes: int) -> tuple[dict, list[np.ndarray]]:
    config = load_config(REPO / "configs" / "policy.toml", [f"splits.train_scenes={scenes}", "splits.val_scenes=0",
                                                            "humans.count=20", "splits.val_humans=4", "face.fast_png=false"])
    worker = local_worker(config)
    configs = {flag: dataclasses.replace(config, face=dataclasses.replace(config.face, fast_png=flag)) for flag in (False, True)}
    totals = {flag: {"seconds": 0.0, "encode": 0.0, "cells": 0, "png_bytes": 0, "samples": 0} for flag in configs}
    same_pixels = same_jpeg = True
    depths = []
    worker.run(plan_scenes(config)[0])  # warm the GL context and the models
    for plan in plan_scenes(config):
        samples = {}
        for flag in (False, True):
            worker.config = configs[flag]
            start = time.perf_counter()
            result = worker.run(plan)
            total = totals[flag]
            total["seconds"] += time.perf_counter() - start
            total["encode"] += result.timings.get("encode", 0.0)
            total["cells"] += len(result.scores)
            total["png_bytes"] += sum(len(s[DEPTH]) for s in result.samples)
            total["samples"] += len(result.samples)
            samples[flag] = result.samples
        for plain, fast in zip(samples[False], samples[True], strict=True):
            same_jpeg &= plain[FACE] == fast[FACE]
            same_pixels &= np.array_equal(decode_depth(plain[DEPTH]), decode_depth(fast[DEPTH]))
            depths.append(decode_depth(plain[DEPTH]))
    worker.close()
    rows = {("fast_png" if flag else "plain"): {
        "level": FAST_PNG_COMPRESSION if flag else PNG_COMPRESSION, "cells": t["cells"], "samples": t["samples"],
        "ms_per_cell": round(t["seconds"] / t["cells"] * 1000, 3), "encode_ms_per_cell": round(t["encode"] / t["cells"] * 1000, 3),
        "png_bytes_per_sample": round(t["png_bytes"] / t["samples"])} for flag, t in totals.items()}
    plain, fast = rows["plain"], rows["fast_png"]
    return {**rows, "same_depth_pixels": bool(same_pixels), "same_face_jpg_bytes": bool(same_jpeg),
            "encode_ms_saved_per_cell": round(plain["encode_ms_per_cell"] - fast["encode_ms_per_cell"], 3),
            "png_bytes_ratio": round(fast["png_bytes_per_sample"] / plain["png_bytes_per_sample"], 3)}, depths


def levels_side_by_side(depths: list[np.ndarray], runs: int) -> dict:
    best = {level: float("inf") for level in range(1, 7)}
    sizes = {}
    for _ in range(runs):
        for level in best:
            start = time.perf_counter()
            sizes[level] = sum(len(cv2.imencode(".png", d, [cv2.IMWRITE_PNG_COMPRESSION, level])[1]) for d in depths)
            best[level] = min(best[level], (time.perf_counter() - start) / len(depths) * 1000)
    return {str(level): {"ms": round(best[level], 3), "bytes": round(sizes[level] / len(depths)),
                         "bytes_vs_level_6": round(sizes[level] / sizes[6], 3)} for level in best}


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=3, help="policy-config scenes, each swept twice (default: %(default)s)")
    parser.add_argument("--runs", type=int, default=3, help="best of this many encodes per level (default: %(default)s)")
    parser.add_argument("--out", default=str(RESULTS / "depth_png.json"))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = get_args_parser().parse_args(argv)
    cv2.setNumThreads(1)
    sweep, depths = sweep_side_by_side(args.scenes)
    write_result({"sweep": sweep, "levels": levels_side_by_side(depths, args.runs), "crops": len(depths),
                  "config": "configs/policy.toml, 20 generated identities, one worker"}, Path(args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
