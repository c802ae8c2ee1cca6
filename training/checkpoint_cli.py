"""`activeface-checkpoint convert`: re-save a checkpoint you trust with tensors and plain data only.

    activeface-checkpoint convert old.pt new.pt --trust

Loading the old file runs any code it holds (full unpickling), hence --trust; the new one loads
with torch's weights-only unpickler like every checkpoint (training/net/checkpoint.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from core.cli import ArgumentParser, run
from core.files import check_name
from core.settings import add_options, option, settings_of
from training.net.checkpoint import CheckpointError, convert


@dataclasses.dataclass(frozen=True, kw_only=True)
class ConvertSettings:
    source: str = option(help="the old checkpoint", positional=True)
    target: str = option(help="where to write the plain-data one", positional=True)
    trust: bool = option(False, "required: loading the source runs any code it holds")


SETTINGS = ConvertSettings


def get_args_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="activeface-checkpoint", description="Convert a trusted checkpoint to plain data.")
    commands = parser.add_subparsers(dest="command", required=True)
    add_options(commands.add_parser("convert", help="re-save a checkpoint you trust with tensors and plain data only"), ConvertSettings)
    return parser


def execute(args: argparse.Namespace | ConvertSettings) -> int:
    args = settings_of(ConvertSettings, args)
    if not args.trust:
        raise CheckpointError("convert loads the old file with full unpickling, which runs any code inside it; "
                              "pass --trust only for a file from a source you trust")
    from schemas.info import check_output

    target = Path(args.target)
    check_name(target.name, "target")
    check_output(target.parent, "target")
    print(f"wrote {convert(Path(args.source), target)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())

