"""Train a HydraNet direction policy on a dataset version.

    python training/train.py --labels ec
    python training/train.py --labels ds --backbone resnet18 --no-depth --epochs 5 --data data/default/latest
    python training/train.py --labels ec --name my-run --resume        # continue runs/my-run/last.pt exactly

The loop itself is training/fit/trainer.py; this module parses and checks the arguments only
(torch is imported after parsing, so `--help` answers at once).
Writes runs/<name>/: best.pt, last.pt, metrics.jsonl, curves.png, confusion.png, config.json.
"""

from __future__ import annotations

import argparse
import re
import sys

from core.cli import ArgumentParser, run
from core.errors import ArgumentError
from core.files import check_name
from core.settings import add_options, settings_of
from schemas.info import check_output
from training.fit.settings import TrainSettings

DEVICE = re.compile(r"auto|cpu|cuda(:\d{1,2})?|mps")


SETTINGS = TrainSettings


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, TrainSettings)  # training.fit.settings: the one place the options live


def check_args(args: argparse.Namespace) -> None:
    rules = [("--batch-size", 1 <= args.batch_size <= 4096, "between 1 and 4096"), ("--lr", 0 < args.lr <= 1, "in (0, 1]"),
             ("--epochs", args.epochs >= 1, ">= 1"), ("--patience", args.patience >= 1, ">= 1"),
             ("--max-steps", args.max_steps is None or args.max_steps >= 1, ">= 1"),
             ("--input-size", all(32 <= n <= 1024 for n in args.input_size), "two sizes in [32, 1024]"),
             ("--workers", 0 <= args.workers <= 64, "between 0 and 64"),
             ("--max-score", args.max_score is None or 0 < args.max_score <= 1, "in (0, 1]"),
             ("--depth-weight", 0 <= args.depth_weight <= 100, "in [0, 100]"),
             ("--replay-steps", 1 <= args.replay_steps <= 1000, "between 1 and 1000"),
             ("--seed", 0 <= args.seed < 2**63, ">= 0"),
             ("--device", DEVICE.fullmatch(args.device) is not None, "auto, cpu, cuda or cuda:N")]
    for flag, ok, allowed in rules:
        if not ok:
            raise ArgumentError(f"{flag} {getattr(args, flag[2:].replace('-', '_'))!r} is out of range; must be {allowed}")
    check_name(args.name, "--name")
    check_output(args.out, "--out")


def execute(args: argparse.Namespace | TrainSettings) -> int:
    """Check, then train; the command line's namespace or settings built in code (the recipe, the matrix)."""
    settings = settings_of(TrainSettings, args)
    check_args(settings)
    from training.fit.trainer import fit

    return fit(settings)


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
