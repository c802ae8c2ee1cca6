"""Offline replay: fly policies over the recorded score grids of a version's val scenes, no rendering.

    python training/replay.py --data /tmp/policy-data/policy/latest
    python training/replay.py --data … --checkpoint runs/policy/best.pt --steps 10 --out runs/replay/policy
    python training/replay.py --data … --policies stay,grid-oracle,labels:ec,parallax

A walk starts at a cell; each step the policy picks a move per axis and the walker moves
one cell (a move off the grid is blocked: the walker stays on that axis). The step's
score is the recorded true-identity score, 0 where no face was detected. Walks start
from every interior cell (outside the label border) and from the 4 centre cells;
results are reported separately for starts with and without a detected face. Every table has
each policy's regret against the optimum (the best final score a walk of as many steps can
reach, by dynamic programming) and against the grid oracle, and its paired difference with
stay, parallax and the grid oracle (mean and 95 % bootstrap interval over scenes).

Policies, all vectorised over walks:
  stay, random, grid-oracle    (the best of the 9 recorded neighbours; stay wins ties)
  grid-optimal                 the first move of the best walk for the steps left (exact, labelers/plan.py)
  labels:<column>              the label column used as a perfect model (labels:all = every column)
  parallax                     the depth rule of training/policies/parallax.py on the recorded depth crops
  model                        a checkpoint run once over the recorded face crops (needs --checkpoint)
Where a policy has no decision for a detected cell (labels outside the border) it stays;
where the face is lost it undoes its last move, as the live model policy does.
Writes <out>/replay.parquet (one row per policy, walk and step), summary.json, results.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from core.cli import ArgumentParser, run
from core.files import json_text, write_text_atomic
from core.settings import add_options, settings_of
from schemas.info import SPLITS, check_output, open_version
from schemas.tables import REPLAY, write_table
from training.offline.engine import DEFAULT_POLICIES, media_column, replay
from training.offline.report import results_markdown
from training.offline.settings import ReplaySettings
from training.offline.walks import ReplayError

SETTINGS = ReplaySettings
REPLAY_RERUN_FILE = "walks.rrd"  # --rerun


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-replay", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, ReplaySettings)


def execute(args: argparse.Namespace | ReplaySettings) -> int:
    """Replay; the command line's namespace or settings built in code (the recipe, the matrix)."""
    args = settings_of(ReplaySettings, args)
    if not 1 <= args.steps <= 1000 or not 0 <= args.workers <= 64 or args.seed < 0:
        raise ReplayError("--steps must be between 1 and 1000, --workers between 0 and 64 and --seed >= 0")
    for flag, value in (("--media", args.media), ("--rerun", args.rerun)):
        if not 0 <= value <= 1000:
            raise ReplayError(f"{flag} {value} is out of range; must be between 0 and 1000 scenes")
    if args.rerun:
        from core.recordings import rerun

        rerun()  # refused before any walk when rerun-sdk is missing
    if args.split not in SPLITS:
        raise ReplayError(f"--split {args.split!r}: choose one of {list(SPLITS)}")
    out = Path(args.out or f"runs/replay/{Path(args.checkpoint).parent.name if args.checkpoint else 'baselines'}")
    check_output(out, "--out")
    data, trained_column = args.data, None
    if args.checkpoint:
        from training.net.checkpoint import load_checkpoint

        state = load_checkpoint(args.checkpoint)  # refuses unsafe and foreign files before anything runs
        data, trained_column = data or state["config"].get("data"), state["label_column"]
    if data is None:
        raise ReplayError("pass --data <version dir> (or --checkpoint, whose dataset is used)")
    version = open_version(data)
    names = args.policies.split(",") if args.policies else list(DEFAULT_POLICIES) + (["model"] if args.checkpoint else [])
    names = [n.strip() for n in names if n.strip()]
    if not names:
        raise ReplayError(f"--policies {args.policies!r} names no policy; e.g. --policies stay,grid-oracle,parallax")
    draw = None
    if args.media or args.rerun:
        column = media_column(version, args.media_labels, trained_column)

        def draw(grids, walks, starts) -> dict:  # a few scenes' walks, drawn (training/media/replay.py) and recorded
            from training.media.recording import write_replay_recording
            from training.media.replay import write_replay_media

            shown = {"labels": column}
            if args.media:
                drawn = write_replay_media(version, grids, walks, starts, args.media, column, out / "media")
                shown.update(scenes=[scene for scene, _ in drawn], index="media/index.html")
            if args.rerun:
                write_replay_recording(version, grids, walks, starts, args.rerun, column, out / REPLAY_RERUN_FILE,
                                       f"{version.info.version}-replay-{args.split}")
                shown["rerun"] = {"scenes": args.rerun, "file": REPLAY_RERUN_FILE}
            return shown
    start = time.perf_counter()
    summary, table, meta = replay(version, names, args.steps, args.checkpoint, args.split, args.seed, args.workers,
                                  not args.no_progress, draw)
    meta["seconds"] = round(time.perf_counter() - start, 2)
    out.mkdir(parents=True, exist_ok=True)
    write_table(table, out / "replay.parquet", REPLAY)
    write_text_atomic(out / "summary.json", json_text({**meta, "results": summary}))
    write_text_atomic(out / "results.md", results_markdown(summary, meta))
    if "index" in meta.get("media", {}):
        from training.media.episodes import scene_folder
        from training.media.site import write_replay_site

        write_replay_site(out, meta, [(s, scene_folder(s)) for s in meta["media"]["scenes"]], list(summary["center"]["all"]))
    print((out / "results.md").read_text())
    print(f"wrote {out} in {meta['seconds']} s")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
