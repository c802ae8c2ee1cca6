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
from core.settings import add_options, settings_of
from training.trial.settings import TrialCommand

SETTINGS = TrialCommand


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-trial", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, TrialCommand)


def execute(args: argparse.Namespace | TrialCommand) -> int:
    from schemas.info import check_output
    from training.trial.fit import run_trial
    from training.trial.matrix import add_row

    command = settings_of(TrialCommand, args)
    check_output(command.out, "--out")
    record = run_trial(command.settings())
    if command.matrix:
        add_row(Path(command.matrix), Path(command.out), record)
        print(f"matrix: {command.matrix}.md")
    print(f"trial: {command.out} in {record['seconds']} s")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
