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

from core.cli import ArgumentParser, run
from core.errors import ArgumentError
from core.files import check_writable
from schemas.info import IMAGES_DIR, check_output, open_version
from schemas.tables import check_version_tables


def get_args_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="activeface-card", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    card = commands.add_parser("card", help="write the version's README.md (dataset card), figures and images/ mirror")
    card.add_argument("--data", default="data/default/latest", help="dataset version folder (default: %(default)s)")
    card.add_argument("--no-figures", action="store_true", help="keep existing figures, do not redraw")
    card.add_argument("--check", action="store_true", help="only check the existing card against the rules")
    card.add_argument("--viewer-scenes", type=int, default=24, metavar="N",
                      help="scenes per split that get a page in the viewer (viewer/index.html); 0: no viewer (default: %(default)s)")
    verify = commands.add_parser("verify", help="recompute hashes and cross-check tables, shards and labels")
    verify.add_argument("--data", default="data/default/latest", help="dataset version folder (default: %(default)s)")
    versions = commands.add_parser("versions", help="list the versions under a root")
    versions.add_argument("--root", default="data", help="output root (default: %(default)s)")
    versions.add_argument("--name", help="only this dataset name")
    diff = commands.add_parser("diff", help="what changed between two versions")
    diff.add_argument("a")
    diff.add_argument("b")
    publish = commands.add_parser("publish", help="write dist/<name>-<version>/ (hub layout); --push uploads it")
    publish.add_argument("--data", default="data/default/latest", help="dataset version folder (default: %(default)s)")
    publish.add_argument("--dist", default="dist", help="export root (default: %(default)s)")
    publish.add_argument("--push", metavar="REPO_ID", help="upload to this hub dataset repo (needs network and a token)")
    publish.add_argument("--research-only", action="store_true",
                         help="push a version whose humans are research-only (the thesis pack) anyway")
    return parser


def execute(args: argparse.Namespace) -> int:
    if args.command == "card":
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
    if args.command == "verify":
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
    if args.command == "versions":
        from datacards.versions import format_versions, list_versions

        if not Path(args.root).is_dir():
            raise ArgumentError(f"--root {args.root!r} is not a folder; pass the output root your sweeps wrote (make dataset OUT=...)")
        print(format_versions(list_versions(Path(args.root), args.name)))
        return 0
    if args.command == "diff":
        from datacards.versions import diff_versions, format_diff

        print(format_diff(diff_versions(Path(args.a), Path(args.b))))
        return 0
    from datacards.card import research_only
    from datacards.publish import PublishError, export_version, push_folder, push_preflight

    version = open_version(args.data)
    check_output(args.dist, "--dist")
    if args.push and research_only(version.info) and not args.research_only:
        raise PublishError(f"{version.path}: its humans are research-only ({version.info.assets['humans']['license']}); "
                           "pushing it needs --research-only (make publish RESEARCH_ONLY=1), or build it with "
                           "assets.humans = \"anny\"")
    token = push_preflight(args.push) if args.push else None  # refuse before writing anything
    folder = export_version(version, Path(args.dist))
    print(f"exported {folder}")
    if args.push:
        print(f"pushed: {push_folder(folder, args.push, token)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
