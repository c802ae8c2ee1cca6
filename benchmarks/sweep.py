"""Sweep benchmark: per-cell cost by stage, 2 workers over 1, worker start-up, against older code in the same run.

    python -m benchmarks.sweep                                  # this tree only: benchmarks/results/sweep.json
    git worktree add /tmp/base d42564a && ln -s $PWD/.venv $PWD/.cache /tmp/base/
    python -m benchmarks.sweep --baseline /tmp/base --rounds 2  # both trees, alternating, side by side

Each measurement is one `benchmarks/sweep_probe.py` process (run in this tree, and in the
baseline checkout with that tree as its working directory): 1 worker, then 2 workers, on the
same scenes. Rounds alternate trees and worker counts; the best round of each is kept, and
only ratios measured in one run are meant to be compared (absolute times on a shared 2-core
box are noisy). cells/s runs from the first scene's start to the last scene's end; worker
start-up (pool start until the last worker is ready) is reported apart. The 1-worker runs also
write every cell, so the two trees' detections, confidences, scores and occlusions are compared
cell by cell.

GPU: with an NVIDIA GPU and its EGL driver, `MUJOCO_GL=egl python -m benchmarks.sweep` renders
there (MuJoCo picks the first EGL device; `MUJOCO_EGL_DEVICE_ID=N` picks another), and
`--set engine.device="cuda"` embeds there; benchmarks/gpu.sh runs both (machine.gl_driver says
which driver drew).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.results import RESULTS, write_result

PARTS = ("render", "occlusion", "detect", "embed", "encode", "write")
HERE = Path(__file__).resolve().parent.parent
PROBE = Path(__file__).resolve().parent / "sweep_probe.py"
THESIS_CELLS = 1700 * 400  # 1,700 scenes x 20x20
POLICY_CELLS = 750 * 400  # configs/policy.toml: 600 + 150 scenes x 20x20


def probe(tree: Path, workers: int, args, cells: Path | None = None, this: bool = True) -> dict:
    """One probe process in `tree`: its stats as a dict."""
    command = [sys.executable, str(PROBE), "--scenes", str(args.scenes), "--grid", str(args.grid), "--workers", str(workers)]
    command += [f"--set={s}" for s in args.set + (args.this_set if this else [])] + (["--cells", str(cells)] if cells else [])
    env = {**os.environ, "PYTHONPATH": str(tree), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"probe in {tree} failed ({out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def per_cell(run: dict) -> dict:
    return {name: round(run["timings"].get(name, 0.0) / run["cells"], 5) for name in PARTS}


def summary(runs: dict[int, list[dict]]) -> dict:
    """The best round of each worker count, and what follows from it."""
    best = {w: max(r, key=lambda s: s["cells"] / s["sweep_seconds"]) for w, r in runs.items()}
    one, two = best[1], best[2]
    rate = {w: best[w]["cells"] / best[w]["sweep_seconds"] for w in best}
    worker_per_cell = one["timings"]["total"] / one["cells"]
    parts = per_cell(one)
    return {
        "version_id": one["version_id"],
        "per_cell_seconds": parts,
        "sum_of_parts_per_cell": round(sum(parts.values()), 5),
        "worker_per_cell": round(worker_per_cell, 5),
        "per_scene_build_seconds": round(one["timings"].get("build", 0.0) / one["scenes"], 4),
        "cells_per_second": {f"{w}_workers": round(r, 3) for w, r in rate.items()},
        "cells_per_second_every_round": {f"{w}_workers": [round(s["cells"] / s["sweep_seconds"], 3) for s in r] for w, r in runs.items()},
        "scaling_2_over_1": round(rate[2] / rate[1], 3),
        "scaling_2_over_1_with_startup": round((two["cells"] / two["seconds"]) / (one["cells"] / one["seconds"]), 3),
        "worker_startup_seconds_2_workers": None if two["worker_startup_seconds"] is None else round(min(s["worker_startup_seconds"] for s in runs[2]), 2),
        "first_scene_after_seconds": {f"{w}_workers": round(min(s["first_scene_after_seconds"] for s in r), 2) for w, r in runs.items()},
        "detected_fraction": round(one["detected"] / one["cells"], 4),
        "projected_core_hours_thesis_scale": round(THESIS_CELLS * worker_per_cell / 3600, 2),
        "projected_policy_version_minutes_2_workers": round(POLICY_CELLS / rate[2] / 60, 1),
    }


def compare_cells(old: list[dict], new: list[dict]) -> dict:
    """The same cells through both trees: detection agreement, confidence and score shifts, occlusion equality."""
    key = lambda r: (r["scene_id"], r["gy"], r["gx"])  # noqa: E731
    a, b = {key(r): r for r in old}, {key(r): r for r in new}
    common = sorted(a.keys() & b.keys())
    both = [k for k in common if a[k]["detected"] and b[k]["detected"]]
    conf = np.array([b[k]["det_confidence"] - a[k]["det_confidence"] for k in both])
    score = np.array([b[k]["score"] - a[k]["score"] for k in both])
    occ = np.array([abs(b[k]["occlusion"] - a[k]["occlusion"]) for k in common])
    return {
        "cells": len(common),
        "detected_fraction": {"baseline": round(np.mean([a[k]["detected"] for k in common]), 4), "this": round(np.mean([b[k]["detected"] for k in common]), 4)},
        "detected_by_baseline_only": sum(1 for k in common if a[k]["detected"] and not b[k]["detected"]),
        "detected_by_this_only": sum(1 for k in common if b[k]["detected"] and not a[k]["detected"]),
        "same_box": round(float(np.mean([all(a[k][c] == b[k][c] for c in ("box_x0", "box_y0", "box_x1", "box_y1")) for k in both])), 4) if both else None,
        "confidence_change": {"mean": round(float(conf.mean()), 4), "sd": round(float(conf.std()), 4)} if both else None,
        "score_change": {"mean": round(float(score.mean()), 5), "max_abs": round(float(np.abs(score).max()), 5)} if both else None,
        "correct_agrees": round(float(np.mean([a[k]["correct"] == b[k]["correct"] for k in both])), 4) if both else None,
        "occlusion_identical": all(a[k]["occlusion"] == b[k]["occlusion"] for k in common),
        "occlusion_abs_difference": {"p99": round(float(np.percentile(occ, 99)), 5), "max": round(float(occ.max()), 5)} if common else None,
    }


def gl_driver() -> str:
    """The GL driver a MuJoCo context of this process loads: "nvidia" (the GPU's EGL), "mesa" (llvmpipe) or what it is."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from pipelines.sim.render import Renderer  # loads torch's triton before GL, as every renderer must

    renderer = Renderer(64, 64)
    try:
        maps = Path("/proc/self/maps").read_text() if Path("/proc/self/maps").is_file() else ""
    finally:
        renderer.close()
    return "nvidia" if "libnvidia-egl" in maps or "libEGL_nvidia" in maps else "mesa" if ("libEGL_mesa" in maps or "libOSMesa" in maps) else "unknown"


def triangle_counts(args) -> dict:
    """The human's triangles drawn per scene with culling (`camera.cull = true`), against all of them (this tree)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from pipelines.config import load_config
    from pipelines.dataset import local_worker
    from pipelines.sweep import plan_scenes

    overrides = [f"splits.train_scenes={args.scenes}", "splits.val_scenes=0", f"grid.cols={args.grid}", f"grid.rows={args.grid}"]
    config = load_config(None, overrides + args.set + args.this_set + ["camera.cull=true"])
    worker = local_worker(config)
    drawn = total = 0
    try:
        for plan in plan_scenes(config):
            kept, count = worker.stage(plan.seed, plan.split).triangles
            drawn, total = drawn + kept, total + count
    finally:
        worker.close()
    return {"drawn": drawn, "total": total, "drawn_fraction": round(drawn / total, 3)}


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=8, help="scenes per run (default: %(default)s)")
    parser.add_argument("--grid", type=int, default=12, help="grid cells per side (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=1, help="alternating rounds; the best of each is kept (default: %(default)s)")
    parser.add_argument("--baseline", type=Path, help="a checkout of older code (e.g. a git worktree of d42564a) run side by side")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override for every run, e.g. face.roi_scale=1.8")
    parser.add_argument("--this-set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override for this tree's runs only (keys older code lacks), e.g. camera.cull=true")
    parser.add_argument("--out", type=Path, default=RESULTS / "sweep.json", help="result JSON (default: %(default)s)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    if args.baseline is not None and not (args.baseline / "pipelines" / "sweep.py").is_file():
        parser.error(f"--baseline {args.baseline}: not a checkout of this project (no pipelines/sweep.py); make one with git worktree add")

    trees = {"this": HERE} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    runs = {name: {1: [], 2: []} for name in trees}
    cells: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for round_index in range(args.rounds):
            for workers in (1, 2):
                for name, tree in trees.items():
                    cell_file = Path(tmp) / f"{name}.json" if workers == 1 and round_index == 0 else None
                    print(f"round {round_index + 1}: {name} ({tree}), {args.scenes} scenes x {args.grid}x{args.grid} cells, {workers} worker(s)", flush=True)
                    runs[name][workers].append(probe(tree, workers, args, cell_file, this=name == "this"))
                    if cell_file:
                        cells[name] = json.loads(cell_file.read_text())
    results = {name: summary(r) for name, r in runs.items()}
    result = {
        "benchmark": "sweep",
        "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or platform.machine(), "python": platform.python_version(),
                    "gl": os.environ.get("MUJOCO_GL", "egl"), "gl_driver": gl_driver()},
        "setup": {"scenes": args.scenes, "grid": args.grid, "rounds": args.rounds, "overrides": args.set, "overrides_this_tree": args.this_set,
                  "baseline": str(args.baseline) if args.baseline else None},
        "goals": {"worker_per_cell": "<= 0.012", "scaling_2_over_1": ">= 1.8", "worker_startup_seconds": "<= 3",
                  "projected_core_hours_thesis_scale": "<= 2.5", "policy_version_minutes": "<= 35"},
        "this": results["this"],
        "human_triangles": triangle_counts(args),
    }
    if "baseline" in results:
        base, this = results["baseline"], results["this"]
        result["baseline"] = base
        result["this_over_baseline"] = {
            "per_cell_speedup": round(base["worker_per_cell"] / this["worker_per_cell"], 3),
            "per_stage_speedup": {k: round(base["per_cell_seconds"][k] / this["per_cell_seconds"][k], 3) if this["per_cell_seconds"][k] else None for k in PARTS},
            "two_worker_speedup": round(this["cells_per_second"]["2_workers"] / base["cells_per_second"]["2_workers"], 3),
        }
        result["same_cells"] = compare_cells(cells["baseline"], cells["this"])
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
