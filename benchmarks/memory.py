"""Worker memory over many scenes: resident set size after every scene of one worker.

    python -m benchmarks.memory                 # 100 scenes of a 4x4 grid, writes benchmarks/results/memory.json
    python -m benchmarks.memory --scenes 300 --grid 6

A leak (textures, GL contexts, MuJoCo models kept per scene) shows as a growing RSS;
the goal is a flat curve: last-10 mean within a few percent of scenes 10-20.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from benchmarks.results import RESULTS, write_result  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.dataset import local_worker  # noqa: E402
from pipelines.sweep import plan_scenes  # noqa: E402
from pipelines.writers import write_scene_result  # noqa: E402


def rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--grid", type=int, default=4)
    parser.add_argument("--out", type=Path, default=RESULTS / "memory.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    config = load_config(None, [f"splits.train_scenes={args.scenes}", "splits.val_scenes=0", f"grid.cols={args.grid}", f"grid.rows={args.grid}"])
    worker = local_worker(config)
    samples = []
    with tempfile.TemporaryDirectory() as tmp:
        for plan in tqdm(plan_scenes(config), unit="scene"):
            write_scene_result(Path(tmp), worker.run(plan))
            samples.append(rss_mib())
    worker.close()
    rss = np.array(samples)
    early, late = float(rss[10:20].mean()), float(rss[-10:].mean())
    slope = float(np.polyfit(np.arange(10, len(rss)), rss[10:], 1)[0]) if len(rss) > 12 else float("nan")
    write_result({"benchmark": "memory", "scenes": args.scenes, "grid": args.grid,
                  "rss_mib_first": round(float(rss[0]), 1), "rss_mib_scenes_10_20": round(early, 1),
                  "rss_mib_last_10": round(late, 1), "growth_last_over_early": round(late / early, 4),
                  "slope_mib_per_scene_after_10": round(slope, 3), "rss_mib_every_10": [round(float(v), 1) for v in rss[::10]]},
                 args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
