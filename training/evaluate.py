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
from core.settings import add_options, settings_of
from training.live.settings import EvalSettings

SETTINGS = EvalSettings


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-eval", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, EvalSettings)


def execute(args: argparse.Namespace | EvalSettings) -> int:
    """Fly the episodes; the command line's namespace or settings built in code (the recipe, the matrix)."""
    import torch

    from training.live.evaluator import evaluate

    torch.set_num_threads(1)
    return evaluate(settings_of(EvalSettings, args))


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
