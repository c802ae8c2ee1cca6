"""One measured sweep run, printed as JSON: what benchmarks.sweep runs in this tree and in a baseline checkout.

    python -m benchmarks.sweep_probe --scenes 8 --grid 12 --workers 2 --cells cells.json

It uses only the sweep API that both trees share (load_config, resolve_inputs, render_gallery,
split_assets, plan_scenes, WorkerContext, run_scenes), so the same file can be run with a
checkout of older code as its working directory (`python benchmarks/sweep_probe.py` there).
`--cells` writes every cell's detection, confidence, score and occlusion, for comparing two
trees on the same cells.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--grid", type=int, default=12)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--cells", type=Path, help="write every cell's detection and score here (JSON)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    started = time.time()

    try:  # this tree's worker server starts beside the gallery, as a sweep command does; older code has none
        from core.engines import start_workers
    except ImportError:
        start_workers = None
    if start_workers is not None and args.workers > 1:
        start_workers("pipelines.engine")
    import pyarrow.parquet as pq

    from pipelines.assets.splits import split_assets
    from pipelines.config import load_config
    from pipelines.dataset import resolve_inputs
    from pipelines.engine import WorkerContext, run_scenes
    from pipelines.face.gallery import render_gallery
    from pipelines.sweep import plan_scenes

    overrides = [f"splits.train_scenes={args.scenes}", "splits.val_scenes=0", f"grid.cols={args.grid}", f"grid.rows={args.grid}"] + args.set
    config = load_config(None, overrides)
    inputs = resolve_inputs(config)
    try:  # this tree resolves the gallery settings in pipelines.resolved; older trees ask the config
        from pipelines.resolved import gallery_settings
    except ImportError:
        gallery_settings = type(config).gallery_settings
    gallery = render_gallery(inputs.pack, gallery_settings(config))
    pools = split_assets(gallery.identity, inputs.object_ids, config.splits, config.dataset.seed)
    plans = plan_scenes(config)
    context = WorkerContext(getattr(inputs, "resolved", config), gallery, pools)  # older trees hand the workers the config
    with tempfile.TemporaryDirectory() as tmp:
        called = time.time()
        stats = run_scenes(plans, context, Path(tmp), args.workers, progress=False)
        if args.cells:
            rows = [row for path in sorted(Path(tmp).rglob("*.parquet")) if "score" in path.name
                    for row in pq.read_table(path).to_pylist()]
            keep = ("scene_id", "gx", "gy", "detected", "det_confidence", "score", "occlusion", "correct", "box_x0", "box_y0", "box_x1", "box_y1")
            args.cells.write_text(json.dumps([{k: r.get(k) for k in keep} for r in rows]))
    startup = getattr(stats, "startup_seconds", None)
    print(json.dumps({
        "cells": stats.cells, "detected": stats.detected, "scenes": stats.scenes,
        "sweep_seconds": stats.sweep_seconds, "seconds": stats.seconds,
        "timings": stats.timings, "version_id": inputs.version_id,
        "first_scene_after_seconds": stats.first_start - called,
        "worker_startup_seconds": startup,  # None: older code does not record it
        "process_seconds": time.time() - started,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
