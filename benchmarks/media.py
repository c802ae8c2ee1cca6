"""What media cost: the viewer of a version, and live evaluations with and without --media, side by side.

    python -m benchmarks.media --data data/default/latest      # a labelled version (default: make dataset's)
    python -m benchmarks.media                                  # a fresh default version, swept and labelled here

Measured in one run: building the viewer (viewer/ of a copy of the version, every scene, as `make card`
writes it), and the same evaluation (stay, oracle, parallax; 1 worker; each a fresh process) alternating:
the code before media existed (`--before`, a git revision checked out in a temporary worktree), this
code without media, this code with media for every episode, so that load on the machine hits all alike.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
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


def eval_seconds(code: Path, version, out: Path, episodes: int, media: int | None) -> float:
    """Wall time of one evaluation in a fresh process, running the code checked out at `code`."""
    command = [sys.executable, "-m", "training.evaluate", "--data", str(version.path), "--policies", "stay,oracle,parallax",
               "--episodes", str(episodes), "--workers", "1", "--out", str(out), "--no-progress"]
    if media is not None:
        command += ["--media", str(media)]
    start = time.perf_counter()
    subprocess.run(command, cwd=code, check=True, stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(code)})
    return time.perf_counter() - start


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/default/latest")
    parser.add_argument("--episodes", type=int, default=6, help="episodes per evaluation (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=2, help="alternating rounds; the best of each is kept (default: %(default)s)")
    parser.add_argument("--before", default="d37b6dd", help="git revision before media existed (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=RESULTS / "media.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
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

        scenes = version.info.counts.scenes
        start = time.perf_counter()
        write_viewer(version, scenes_per_split=scenes)
        viewer_seconds = time.perf_counter() - start
        viewer_bytes = sum(p.stat().st_size for p in (copy / "viewer").iterdir())
        before = tmp / "before"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(before), args.before], cwd=REPO, check=True)
        (before / ".cache").symlink_to(REPO / ".cache")  # the occluder pool and the generated humans, built once
        try:
            runs = (("before_media", before, None), ("no_media", REPO, 0), ("media", REPO, args.episodes))
            best = {name: float("inf") for name, _, _ in runs}
            for round_ in range(args.rounds):
                for name, code, media in runs:
                    seconds = eval_seconds(code, version, tmp / f"eval-{name}-{round_}", args.episodes, media)
                    best[name] = min(best[name], seconds)
                    print(name, round(seconds, 2), flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(before)], cwd=REPO, check=False)
        same = (tmp / "eval-before_media-0" / "episodes.parquet").read_bytes() == (tmp / "eval-no_media-0" / "episodes.parquet").read_bytes()
        media_bytes = sum(p.stat().st_size for p in (tmp / "eval-media-0" / "media").rglob("*") if p.is_file())
    result = {"benchmark": "media", "data": version.info.version, "scenes": scenes, "viewer_seconds": round(viewer_seconds, 2),
              "viewer_megabytes": round(viewer_bytes / 1e6, 2), "episodes": args.episodes, "policies": 3, "rounds": args.rounds,
              **{f"eval_seconds_{k}": round(v, 2) for k, v in best.items()},
              "before": args.before, "same_episodes_as_before": same,
              "no_media_over_before_media": round(best["no_media"] / best["before_media"], 3),
              "media_over_no_media": round(best["media"] / best["no_media"], 2),
              "media_seconds_per_episode": round((best["media"] - best["no_media"]) / args.episodes, 2),
              "media_megabytes_per_episode": round(media_bytes / 1e6 / args.episodes, 2)}
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
