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
from schemas.info import check_output
from training.fit.settings import DEFAULTS, TrainSettings
from training.net.backbones import BACKBONES

DEVICE = re.compile(r"auto|cpu|cuda(:\d{1,2})?|mps")


def get_args_parser() -> argparse.ArgumentParser:
    D = DEFAULTS  # training.fit.settings: the one place the defaults live
    p = ArgumentParser(prog="activeface-train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--labels", required=True, help="label column of labels.parquet (ds, ir, ss, ec, plan or a variant)")
    p.add_argument("--data", default=D.data, help="dataset version folder (default: %(default)s)")
    p.add_argument("--backbone", default=D.backbone, choices=sorted(BACKBONES), help="torchvision backbone (default: %(default)s)")
    p.add_argument("--no-depth", action="store_true", help="drop the depth head (and its loss)")
    p.add_argument("--views", type=int, choices=(1, 2), default=D.views,
                   help="1: the current crop; 2: also the previous crop and move (parallax; trained from recorded "
                        "neighbours) (default: %(default)s)")
    p.add_argument("--pretrained", action="store_true", help="start from torchvision's ImageNet weights (needs them cached or network)")
    p.add_argument("--epochs", type=int, default=D.epochs, help="maximum epochs (default: %(default)s)")
    p.add_argument("--max-steps", type=int, default=D.max_steps, help="stop after this many optimiser steps in total")
    p.add_argument("--batch-size", type=int, default=D.batch_size, help="(default: %(default)s)")
    p.add_argument("--input-size", type=int, nargs=2, metavar=("H", "W"), default=D.input_size,
                   help="network input height and width; crops are resized to it (default: the thesis %(default)s)")
    p.add_argument("--workers", type=int, default=D.workers, help="DataLoader worker processes decoding and augmenting (default: %(default)s)")
    p.add_argument("--lr", type=float, default=D.lr, help="Adam learning rate (default: %(default)s)")
    p.add_argument("--schedule", choices=("plateau", "cosine"), default=D.schedule,
                   help="plateau: halve the lr when val loss stalls (thesis); cosine: warm-up then cosine to 0 over the budget "
                        "(default: %(default)s)")
    p.add_argument("--patience", type=int, default=D.patience, help="early stopping: epochs without a better selection score (default: %(default)s)")
    p.add_argument("--select", choices=("replay", "loss"), default=D.select,
                   help="best.pt: the epoch with the best replay gain on the val grids, or the lowest val loss; both are "
                        "recorded (default: %(default)s)")
    p.add_argument("--replay-steps", type=int, default=D.replay_steps, help="walk length of the selection replay (default: %(default)s)")
    p.add_argument("--depth-weight", type=float, default=D.depth_weight, help="weight of the depth MSE (default: %(default)s)")
    p.add_argument("--max-score", type=float, default=D.max_score,
                   help="drop training samples whose score is above this (ref used 0.85 on another score scale; "
                        "default: keep all, the drop count is printed)")
    p.add_argument("--seed", type=int, default=D.seed, help="data order, augmentation and initialisation seed (default: %(default)s)")
    p.add_argument("--device", default=D.device, help="auto (CUDA when present), cpu, cuda, cuda:N (default: %(default)s)")
    p.add_argument("--out", default=D.out, help="runs root (default: %(default)s)")
    p.add_argument("--name", default=D.name, help="run folder name (default: <labels>-<backbone>-<depth|nodepth>)")
    p.add_argument("--resume", action="store_true", help="continue runs/<name>/last.pt exactly (same batches, same lr)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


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
    settings = args if isinstance(args, TrainSettings) else TrainSettings.from_namespace(args)
    check_args(settings)
    from training.fit.trainer import fit

    return fit(settings)


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
