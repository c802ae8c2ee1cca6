"""`activeface-trial` (or `python -m training.trial`): one policy trial in minutes: cached crops -> small net -> replay, recorded in a matrix.

    python -m training.trial --data /data/policy/latest --out runs/trials/rgbd-move-s0
    python -m training.trial --data … --inputs rgb,depth,cell --out runs/trials/rgbd-feat-move-s0   # one move per cell, no clock
    python -m training.trial --data … --inputs rgb --target value --seed 1 --out runs/trials/rgb-value-s1
    python -m training.trial --data … --dagger 3 --lost --out runs/trials/any-move-dagger

The first trial on a version caches its crops (decoded and resized once, uint8, memory-mapped,
in the machine cache: training/trial/cache.py); later trials open them in a second. The net reads
only what `--inputs` names (schemas/inputs.py: crops and the face pipeline's outputs; privileged
inputs are refused) and learns exact move values (training/trial/targets.py). Each trial writes
<out>/trial.pt (a checkpoint `activeface-eval --checkpoint` flies live) and <out>/trial.json, and
adds its row to the experiment matrix (<matrix>.jsonl and .md, default runs/trials/matrix).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from core.cli import ArgumentParser, run

DEFAULT_MATRIX = "runs/trials/matrix"


def get_args_parser() -> argparse.ArgumentParser:
    from schemas.inputs import DEFAULT_POLICY_INPUTS
    from training.trial.targets import TARGETS

    p = ArgumentParser(prog="activeface-trial", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="dataset version folder")
    p.add_argument("--out", required=True, help="trial folder (trial.pt, trial.json)")
    p.add_argument("--inputs", default=",".join(DEFAULT_POLICY_INPUTS), help="comma list of policy inputs (schemas/inputs.py; `cell`: every "
                   "cell feature; `left`: the moves left in the episode, with --target move; default: %(default)s)")
    p.add_argument("--size", default="48x40", help="crop size H x W the net reads (default: %(default)s)")
    p.add_argument("--target", choices=TARGETS, default="move", help="(default: %(default)s)")
    p.add_argument("--soon-weight", type=float, default=0.1, help="value target: weight of the mean score along the way "
                   "(ties toward sooner gains; default: %(default)s)")
    p.add_argument("--temperature", type=float, default=0.01, help="rank target: softmax temperature in score units "
                   "(default: %(default)s)")
    p.add_argument("--width", type=int, default=32, help="channels of the first convolution (default: %(default)s)")
    p.add_argument("--lost", action="store_true", help="also learn and act where the face is lost (needs a version with "
                   "undetected crops, e.g. configs/policy.toml)")
    p.add_argument("--epochs", type=int, default=3, help="(default: %(default)s)")
    p.add_argument("--batch-size", type=int, default=256, help="(default: %(default)s)")
    p.add_argument("--lr", type=float, default=2e-3, help="peak learning rate, one-cycle (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="(default: %(default)s)")
    p.add_argument("--dagger", type=int, default=0, help="on-policy iterations after the first fit (default: %(default)s)")
    p.add_argument("--dagger-epochs", type=int, default=2, help="epochs per on-policy iteration (default: %(default)s)")
    p.add_argument("--steps", type=int, default=10, help="moves per replay walk (default: %(default)s)")
    p.add_argument("--workers", type=int, default=2, help="processes building the crop cache (default: %(default)s)")
    p.add_argument("--threads", type=int, default=2, help="torch threads (default: %(default)s)")
    p.add_argument("--matrix", default=DEFAULT_MATRIX, help="experiment matrix path without suffix; '' for none (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true")
    return p


def parse_size(text: str) -> tuple[int, int]:
    from training.trial.fit import TrialError

    try:
        height, width = (int(n) for n in text.lower().split("x"))
    except ValueError:
        raise TrialError(f"--size {text!r} is not H x W, e.g. 48x40") from None
    return height, width


def execute(args: argparse.Namespace) -> int:
    from schemas.info import check_output
    from training.trial.fit import TrialError, TrialSettings, run_trial
    from training.trial.matrix import add_row
    from training.trial.net import TrialArgs

    check_output(args.out, "--out")
    try:
        trial_args = TrialArgs(inputs=tuple(n.strip() for n in args.inputs.split(",") if n.strip()), size=parse_size(args.size),
                               target=args.target, width=args.width, acts_when_lost=args.lost, soon_weight=args.soon_weight,
                               temperature=args.temperature)
    except ValueError as exc:
        if isinstance(exc, TrialError) or type(exc).__name__ == "InputError":
            raise
        raise TrialError(f"{exc}; see --help for the ranges") from None
    settings = TrialSettings(data=args.data, out=args.out, args=trial_args, epochs=args.epochs, batch_size=args.batch_size,
                             lr=args.lr, seed=args.seed, dagger=args.dagger, dagger_epochs=args.dagger_epochs, steps=args.steps,
                             workers=args.workers, threads=args.threads, progress=not args.no_progress)
    record = run_trial(settings)
    if args.matrix:
        add_row(Path(args.matrix), Path(args.out), record)
        print(f"matrix: {args.matrix}.md")
    print(f"trial: {args.out} in {record['seconds']} s")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
