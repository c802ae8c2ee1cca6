"""Closed-loop evaluation: fly the trained policy (and baselines) in the live simulator.

    python training/evaluate.py --checkpoint runs/ec-efficientnet_b0-depth/best.pt --episodes 500 --steps 10
    python training/evaluate.py --checkpoint … --scenario urban --start random --policies model,stay,oracle
    python training/evaluate.py --data data/default/latest --policies stay,random,oracle --episodes 20
    python training/evaluate.py --checkpoint runs/policy/best.pt --data data/policy_thesis/latest --transfer
    python training/evaluate.py --checkpoint … --episodes 100 --media 4      # videos of the first 4 episodes

Episodes use the dataset's validation humans and objects only (never seen in training),
with fresh placements; every policy flies the same episodes from the same start.
Writes <out>/episodes.parquet, summary.json, results.md and curves.png; with --media N, <out>/media/.
"""

from __future__ import annotations

import argparse
import sys

from core.cli import ArgumentParser, run
from core.engines import ENGINES
from training.policies.registry import POLICIES

START_MODES = ("center", "random", "any")  # what training.live.episodes implements (EpisodeSetup.start)


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-eval", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", help="a train.py checkpoint (best.pt); needed for the 'model' policy")
    p.add_argument("--data", help="dataset version (default: the one the checkpoint was trained on)")
    p.add_argument("--transfer", action="store_true",
                   help="fly the checkpoint in the val world of another version (--data) whose humans come from another "
                        "source than its training version's, e.g. a policy trained on generated identities on the thesis pack")
    p.add_argument("--episodes", type=int, default=500, help="(default: %(default)s)")
    p.add_argument("--steps", type=int, default=10, help="moves per episode (default: %(default)s)")
    p.add_argument("--scenario", default=None, help="scenario pack name or *.toml (default: the dataset's)")
    p.add_argument("--start", choices=START_MODES, default="center",
                   help="center: face-aligned start; random: anywhere in the grid; both redraw the placement until the "
                        "start view shows a face (--redraws). any: the centre as drawn, face or not (default: %(default)s)")
    p.add_argument("--redraws", type=int, default=20, help="most placements redrawn per episode for a detected start (default: %(default)s)")
    p.add_argument("--step-size", type=float, default=None, help="metres per move (default: the grid spacing)")
    p.add_argument("--policies", default="model,stay,random,oracle,parallax", help=f"comma list from {sorted(POLICIES)}, or package.module:Name of your own policy (an object with decide(); "
                        "default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="(default: %(default)s)")
    p.add_argument("--workers", type=int, default=2, help="episode worker processes (default: %(default)s)")
    p.add_argument("--engine", choices=list(ENGINES), default="local",
                   help="local process pool, or Ray actors (local instance, or RAY_ADDRESS) (default: %(default)s)")
    p.add_argument("--media", type=int, default=0, metavar="N",
                   help="also write, for the first N episodes, every policy's camera video (MP4), crop filmstrip and a "
                        "side-by-side figure, and media/index.html to look at them (default: %(default)s, none)")
    p.add_argument("--out", default=None, help="output folder (default: runs/eval/<scenario>-<run>)")
    p.add_argument("--no-progress", action="store_true")
    return p


def execute(args: argparse.Namespace) -> int:
    import torch

    from training.live.evaluator import evaluate

    torch.set_num_threads(1)
    return evaluate(args)


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
