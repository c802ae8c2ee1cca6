"""What media cost: the viewer of a version, and live evaluations with and without --media, side by side.

    python -m benchmarks.media --data data/default/latest      # a labelled version (default: make dataset's)
    python -m benchmarks.media                                  # a fresh default version, swept and labelled here

Measured in one run: building the viewer (viewer/ of a copy of the version, every scene, as `make card`
writes it), and the same evaluation (stay, oracle, parallax; 1 worker) alternating without media, with
media for every episode, and without media again, so that load on the machine hits all alike. The two
runs without media bound the noise; with --media 0 the episode loop renders and writes nothing more.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from benchmarks.results import RESULTS, write_result
from schemas.info import DatasetError, open_version

REPO = Path(__file__).resolve().parent.parent


def default_version(root: Path):
    from labelers.cli import main as labels
    from pipelines.cli import main as sweep

    assert sweep(["--config", str(REPO / "configs" / "default.toml"), "--out", str(root), "--no-progress"]) == 0
    assert labels(["--data", str(root / "default" / "latest"), "--method", "all", "--no-figures"]) == 0
    return open_version(root / "default" / "latest")


def eval_seconds(version, out: Path, episodes: int, media: int) -> float:
    from training.evaluate import main as evaluate

    start = time.perf_counter()
    assert evaluate(["--data", str(version.path), "--policies", "stay,oracle,parallax", "--episodes", str(episodes),
                     "--media", str(media), "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/default/latest")
    parser.add_argument("--episodes", type=int, default=6, help="episodes per evaluation (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds; the best of each is kept (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=RESULTS / "media.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        try:
            source = open_version(args.data)
            if not source.info.labels:
                raise DatasetError("no labels")
        except (DatasetError, ValueError):
            print(f"{args.data} is not a labelled version: sweeping configs/default.toml here")
            source = default_version(tmp / "data")
        copy = tmp / "copy" / source.path.name
        shutil.copytree(source.path, copy)
        version = open_version(copy)
        from datacards.viewer import write_viewer

        scenes = int(version.info.counts["scenes"])
        start = time.perf_counter()
        write_viewer(version, scenes_per_split=scenes)
        viewer_seconds = time.perf_counter() - start
        viewer_bytes = sum(p.stat().st_size for p in (copy / "viewer").iterdir())
        best = {"no_media": float("inf"), "media": float("inf"), "no_media_again": float("inf")}
        for round_ in range(args.rounds):
            for name, media in (("no_media", 0), ("media", args.episodes), ("no_media_again", 0)):
                seconds = eval_seconds(version, tmp / f"eval-{name}-{round_}", args.episodes, media)
                best[name] = min(best[name], seconds)
                print(name, round(seconds, 2), flush=True)
        media_bytes = sum(p.stat().st_size for p in (tmp / "eval-media-0" / "media").rglob("*") if p.is_file())
    result = {"benchmark": "media", "data": version.info.version, "scenes": scenes, "viewer_seconds": round(viewer_seconds, 2),
              "viewer_megabytes": round(viewer_bytes / 1e6, 2), "episodes": args.episodes, "policies": 3, "rounds": args.rounds,
              **{f"eval_seconds_{k}": round(v, 2) for k, v in best.items()},
              "no_media_again_over_no_media": round(best["no_media_again"] / best["no_media"], 3),
              "media_over_no_media": round(best["media"] / best["no_media"], 2),
              "media_seconds_per_episode": round((best["media"] - best["no_media"]) / args.episodes, 2),
              "media_megabytes_per_episode": round(media_bytes / 1e6 / args.episodes, 2)}
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
