"""Dataset cards, verification, versions and publishing.

    activeface-card card --data data/default/latest        # README.md + figures + images/ mirror
    activeface-card verify --data data/default/latest      # exit 1 and one line per problem
    activeface-card versions --root data                   # every version, with card/verified status
    activeface-card diff data/default/vA data/default/vB
    activeface-card publish --data data/default/latest --dist dist [--push org/name]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

from core.cli import ArgumentParser, run
from core.errors import ArgumentError
from core.files import check_writable
from core.registry import Registry
from core.settings import add_options, from_namespace
from datacards.settings import CardSettings, DiffSettings, PublishSettings, VerifySettings, VersionsSettings
from schemas.info import IMAGES_DIR, check_output, open_version
from schemas.tables import check_version_tables


def get_args_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="activeface-card", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    for name, (settings, _, help_text) in SUBCOMMANDS.items():
        add_options(commands.add_parser(name, help=help_text), settings)
    return parser


def card(args: CardSettings) -> int:
    from datacards.card import write_card
    from datacards.rules import check_card

    if not 0 <= args.viewer_scenes <= 100_000:
        raise ArgumentError(f"--viewer-scenes {args.viewer_scenes} is out of range; must be between 0 and 100000")
    version = open_version(args.data, rewrites=() if args.check else (IMAGES_DIR + "/",), check_sums=not args.check)
    check_version_tables(version)  # nothing is written into a version with a bad table
    if not args.check:
        check_writable(version.path, "--data")
        path = write_card(version, figures=not args.no_figures, viewer_scenes=args.viewer_scenes)
        print(f"wrote {path}")
        version = open_version(version.path)
    problems = check_card(version)
    for problem in problems:
        print(f"card: {problem}", file=sys.stderr)
    return 1 if problems else 0


def verify(args: VerifySettings) -> int:
    from datacards.verify import STAMP_FILE, verify_version, write_stamp

    report = verify_version(args.data)
    try:
        write_stamp(args.data, report)
        stamp = ""
    except OSError as exc:  # a read-only copy (a download, a mounted archive) is verified all the same
        stamp = f"; no {STAMP_FILE} written ({exc.strerror or exc})"
    for problem in report.problems:
        print(f"problem: {problem}")
    print(f"{'verified' if report.ok else 'FAILED'}: {Path(args.data).resolve()} ({report.checked}){stamp}")
    return 0 if report.ok else 1


def versions(args: VersionsSettings) -> int:
    from datacards.versions import format_versions, list_versions

    if not Path(args.root).is_dir():
        raise ArgumentError(f"--root {args.root!r} is not a folder; pass the output root your sweeps wrote (make dataset OUT=...)")
    print(format_versions(list_versions(Path(args.root), args.name)))
    return 0


def diff(args: DiffSettings) -> int:
    from datacards.versions import diff_versions, format_diff

    print(format_diff(diff_versions(Path(args.a), Path(args.b))))
    return 0


def publish(args: PublishSettings) -> int:
    from datacards.card import research_only
    from datacards.publish import PublishError, export_version, push_folder, push_preflight

    version = open_version(args.data)
    check_output(args.dist, "--dist")
    if args.push and research_only(version.info) and not args.research_only:
        raise PublishError(f"{version.path}: its humans are research-only ({version.info.assets.humans.license}); "
                           "pushing it needs --research-only (make publish RESEARCH_ONLY=1), or build it with "
                           "assets.humans = \"anny\"")
    token = push_preflight(args.push) if args.push else None  # refuse before writing anything
    folder = export_version(version, Path(args.dist))
    print(f"exported {folder}")
    if args.push:
        print(f"pushed: {push_folder(folder, args.push, token)}")
    return 0


# subcommand -> (its settings, what runs it, its help)
SUBCOMMANDS: Registry[tuple[type, Callable, str]] = Registry("card subcommand", {
    "card": (CardSettings, card, "write the version's README.md (dataset card), figures and images/ mirror"),
    "verify": (VerifySettings, verify, "recompute hashes and cross-check tables, shards and labels"),
    "versions": (VersionsSettings, versions, "list the versions under a root"),
    "diff": (DiffSettings, diff, "what changed between two versions"),
    "publish": (PublishSettings, publish, "write dist/<name>-<version>/ (hub layout); --push uploads it"),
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
