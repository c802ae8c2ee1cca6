"""Each setting of data version 1.1 alone on top of 1.0, then all together: speed per stage and what it does to the data.

    python -m benchmarks.sweep_changes --scenes 8 --grid 12    # benchmarks/results/sweep_changes.json

One `benchmarks/sweep_probe.py` process per variant (1 worker, this tree, the same scenes), as
benchmarks/sweep.py runs them: its per-cell cost by stage, and its cells compared with the 1.0
run's cell by cell (detections gained and lost, score change, |occlusion difference|). Rounds
alternate the variants; the fastest round of each is kept. Only ratios within one run are meant
to be compared (absolute times on a shared 2-core box are noisy).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from types import SimpleNamespace

from benchmarks.results import RESULTS, write_result
from benchmarks.sweep import HERE, PARTS, compare_cells, per_cell, probe

V1_0 = 'dataset.version="1.0.0"'
VARIANTS = {  # name -> overrides; each 1.1 setting alone on 1.0 (pipelines/versions.py), then 1.1 itself
    "1.0": [V1_0],
    "camera.cull": [V1_0, "camera.cull=true"],
    "face.roi_scale=1.5": [V1_0, "face.roi_scale=1.5"],
    "face.occlusion=depth": [V1_0, 'face.occlusion="depth"'],
    "face.pyramid=geometry": [V1_0, 'face.pyramid="geometry"'],
    "face.fast_png": [V1_0, "face.fast_png=true"],
    "1.1": ['dataset.version="1.1.0"'],
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=8, help="scenes per run (default: %(default)s)")
    parser.add_argument("--grid", type=int, default=12, help="grid cells per side (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=1, help="alternating rounds; the fastest of each variant is kept (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=RESULTS / "sweep_changes.json", help="result JSON (default: %(default)s)")
    args = parser.parse_args(argv)
    runs: dict[str, list[dict]] = {name: [] for name in VARIANTS}
    cells: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for round_index in range(args.rounds):
            for name, overrides in VARIANTS.items():
                print(f"round {round_index + 1}: {name}, {args.scenes} scenes x {args.grid}x{args.grid} cells, 1 worker", flush=True)
                cell_file = Path(tmp) / f"{len(cells)}.json" if round_index == 0 else None
                settings = SimpleNamespace(scenes=args.scenes, grid=args.grid, set=overrides, this_set=[])
                runs[name].append(probe(HERE, 1, settings, cell_file))
                if cell_file:
                    cells[name] = json.loads(cell_file.read_text())
    best = {name: min(r, key=lambda s: s["timings"]["total"] / s["cells"]) for name, r in runs.items()}
    base = best["1.0"]["timings"]["total"] / best["1.0"]["cells"]
    variants = {}
    for name, run in best.items():
        worker = run["timings"]["total"] / run["cells"]
        variants[name] = {"version_id": run["version_id"], "worker_per_cell": round(worker, 5), "speedup_over_1_0": round(base / worker, 3),
                          "per_cell_seconds": per_cell(run), "detected_fraction": round(run["detected"] / run["cells"], 4),
                          "every_round_worker_per_cell": [round(r["timings"]["total"] / r["cells"], 5) for r in runs[name]],
                          "against_1_0": None if name == "1.0" else compare_cells(cells["1.0"], cells[name])}
    write_result({"benchmark": "sweep_changes", "setup": {"scenes": args.scenes, "grid": args.grid, "rounds": args.rounds, "parts": list(PARTS)},
                  "variants": variants}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
