"""Dataset cards, verification, versions and publishing.

    activeface-card card --data data/default/latest        # README.md + figures + images/ mirror
    activeface-card verify --data data/default/latest      # exit 1 and one line per problem
    activeface-card versions --root data                   # every version, with card/verified status
    activeface-card diff data/default/vA data/default/vB
    activeface-card publish --data data/default/latest --dist dist [--push org/name]
    activeface-card rerun --data data/default/latest       # <version>/scenes.rrd: score grids and label moves, for Rerun
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

from core.cli import ArgumentParser, run
from core.registry import Registry
from core.settings import add_options, from_namespace
from datacards.commands import card, diff, publish, rerun, verify, versions
from datacards.settings import CardSettings, DiffSettings, PublishSettings, RerunSettings, VerifySettings, VersionsSettings


def get_args_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="activeface-card", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    for name, (settings, _, help_text) in SUBCOMMANDS.items():
        add_options(commands.add_parser(name, help=help_text), settings)
    return parser


# subcommand -> (its settings, what runs it, its help)
SUBCOMMANDS: Registry[tuple[type, Callable, str]] = Registry("card subcommand", {
    "card": (CardSettings, card, "write the version's README.md (dataset card), figures and images/ mirror"),
    "verify": (VerifySettings, verify, "recompute hashes and cross-check tables, shards and labels"),
    "versions": (VersionsSettings, versions, "list the versions under a root"),
    "diff": (DiffSettings, diff, "what changed between two versions"),
    "publish": (PublishSettings, publish, "write dist/<name>-<version>/ (hub layout); --push uploads it"),
    "rerun": (RerunSettings, rerun, "a Rerun recording of the version's scenes: score grids and label moves (needs rerun-sdk)"),
})


def execute(args) -> int:
    """The subcommand of a parsed command line, or the one whose settings are given (built in code)."""
    for settings, runner, _ in SUBCOMMANDS.values():
        if isinstance(args, settings):
            return runner(args)
    settings, runner, _ = SUBCOMMANDS[args.command]
    return runner(from_namespace(settings, args))


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
