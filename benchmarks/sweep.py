"""Sweep benchmark: window vs full frame per core, per-cell cost by stage, worker overhead, scaling.

    python -m benchmarks.sweep                    # writes benchmarks/results/sweep.json
    python -m benchmarks.sweep --scenes 4 --grid 10

The full-frame path (`camera.window = "full"`, one worker) and the window path run the
same scenes in the same run; the window's speed-up per core is their ratio. Both worker
counts run the same scenes in the same process run, side by side, in
alternating rounds (the best round of each is kept); only ratios are meant to be
compared, since absolute times on a shared 2-core box are noisy. cells/s is measured
from the first scene's start to the last scene's end (worker start-up excluded, and
reported separately as *_with_startup).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from benchmarks.results import RESULTS, write_result  # noqa: E402
from pipelines.assets.splits import split_assets  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.dataset import resolve_inputs  # noqa: E402
from pipelines.engine import WorkerContext, run_scenes  # noqa: E402
from pipelines.face.gallery import render_gallery  # noqa: E402
from pipelines.sweep import plan_scenes  # noqa: E402

PARTS = ("render", "occlusion", "detect", "embed", "encode", "write")
WINDOWS = ("full", "face")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=8, help="scenes per worker-count run (default: %(default)s)")
    parser.add_argument("--grid", type=int, default=12, help="grid cells per side (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=1, help="alternating rounds; the best of each is kept (default: %(default)s)")
    parser.add_argument("--engines", default="local,ray", help="engines to compare (default: %(default)s)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override for both paths, e.g. face.roi_scale=1.8")
    parser.add_argument("--out", type=Path, default=RESULTS / "sweep.json", help="result JSON (default: %(default)s)")
    args = parser.parse_args(argv)

    base = [f"splits.train_scenes={args.scenes}", "splits.val_scenes=0", f"grid.cols={args.grid}", f"grid.rows={args.grid}"] + args.set
    configs = {window: load_config(None, base + [f"camera.window={window}"]) for window in WINDOWS}
    contexts = {}
    for window, config in configs.items():
        inputs = resolve_inputs(config)
        gallery = render_gallery(inputs.pack, config.gallery_settings())
        pools = split_assets(gallery.identity, inputs.object_ids, config.splits, config.dataset.seed)
        contexts[window] = WorkerContext(config, gallery, pools)
    plans = plan_scenes(configs["face"])

    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    # the full frame runs once per round on one local worker: the per-core baseline of the window path
    keys = [("full", "local", 1)] + [("face", e, w) for e in engines for w in (1, 2)]
    runs: dict[tuple[str, str, int], list] = {k: [] for k in keys}
    for round_index in range(args.repeats):
        for window, engine, workers in keys:
            with tempfile.TemporaryDirectory() as tmp:
                print(f"round {round_index + 1}: camera.window={window}, {engine}, {len(plans)} scenes x {args.grid}x{args.grid} cells, {workers} worker(s)")
                runs[(window, engine, workers)].append(run_scenes(plans, contexts[window], Path(tmp), workers, progress=True, engine=engine))
    best_all = {k: max(r, key=lambda s: s.cells / s.sweep_seconds) for k, r in runs.items()}
    best = {w: best_all[("face", "local", w)] for w in (1, 2)}

    def split(stats) -> dict:
        return {name: round(stats.timings.get(name, 0.0) / stats.cells, 5) for name in PARTS}

    single, full = best[1], best_all[("full", "local", 1)]
    per_cell = split(single)
    parts_sum = sum(per_cell.values())
    worker_per_cell = single.timings["total"] / single.cells
    full_per_cell = full.timings["total"] / full.cells
    rate = {w: best[w].cells / best[w].sweep_seconds for w in best}
    full_rate = full.cells / full.sweep_seconds
    rate_all = {f"{w}_{e}_{n}_workers": [round(s.cells / s.sweep_seconds, 3) for s in r] for (w, e, n), r in runs.items()}
    by_engine = {f"{e}_{w}_workers": round(best_all[("face", e, w)].cells / best_all[("face", e, w)].sweep_seconds, 3)
                 for e in engines for w in (1, 2)}
    thesis_cells = 1700 * 400
    wall = {w: best[w].cells / best[w].seconds for w in best}
    result = {
        "benchmark": "sweep",
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(), "python": platform.python_version()},
        "setup": {"scenes": len(plans), "grid": args.grid, "cells_per_run": single.cells, "resolution": [configs["face"].camera.width, configs["face"].camera.height],
                  "roi_scale": configs["face"].face.roi_scale},
        "window_vs_full_frame": {
            "cells_per_second_1_worker": {"face": round(rate[1], 3), "full": round(full_rate, 3)},
            "speedup_per_core": round(rate[1] / full_rate, 3),
            "speedup_goal": ">= 2.5",
            "per_cell_seconds": {"face": per_cell, "full": split(full)},
            "worker_per_cell": {"face": round(worker_per_cell, 5), "full": round(full_per_cell, 5)},
            "detected_fraction": {"face": round(single.detected / single.cells, 4), "full": round(full.detected / full.cells, 4)},
        },
        "per_cell_seconds": per_cell,
        "per_scene_build_seconds": round(single.timings.get("build", 0.0) / single.scenes, 4),
        "sum_of_parts_per_cell": round(parts_sum, 5),
        "worker_per_cell": round(worker_per_cell, 5),
        "worker_over_parts_ratio": round(worker_per_cell / parts_sum, 3),
        "worker_over_parts_goal": "<= 1.2",
        "cells_per_second": {f"{w}_workers": round(r, 3) for w, r in rate.items()},
        "cells_per_second_every_round": rate_all,
        "cells_per_second_by_engine": by_engine,
        "scaling_2_over_1_by_engine": {e: round(by_engine[f"{e}_2_workers"] / by_engine[f"{e}_1_workers"], 3) for e in engines},
        "projected_core_hours_thesis_scale": round(thesis_cells * worker_per_cell / 3600, 1),
        "projected_core_hours_thesis_scale_full_frame": round(thesis_cells * full_per_cell / 3600, 1),
        "projected_core_hours_goal": "<= 5",
        "cells_per_second_with_startup": {f"{w}_workers": round(r, 3) for w, r in wall.items()},
        "scaling_2_over_1": round(rate[2] / rate[1], 3),
        "scaling_2_over_1_with_startup": round(wall[2] / wall[1], 3),
        "scaling_goal": ">= 1.8",
        "detected_fraction": round(single.detected / single.cells, 3),
    }
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
