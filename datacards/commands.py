"""What each `activeface-card` subcommand does, on its typed settings (datacards/settings.py); datacards/cli.py routes to them."""

from __future__ import annotations

import sys
from pathlib import Path

from core.errors import ArgumentError
from core.files import check_writable
from datacards.settings import CardSettings, DiffSettings, PublishSettings, RerunSettings, VerifySettings, VersionsSettings
from schemas.info import IMAGES_DIR, SCENES_RRD, check_output, open_version
from schemas.tables import check_version_tables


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


def rerun(args: RerunSettings) -> int:
    from core.recordings import rerun as rerun_sdk
    from datacards.recording import write_scene_recording

    if not 0 < args.scenes <= 100_000:
        raise ArgumentError(f"--scenes {args.scenes} is out of range; must be between 1 and 100000")
    rerun_sdk()  # refused before anything is read when rerun-sdk is missing
    version = open_version(args.data)
    check_version_tables(version)
    out = Path(args.out) if args.out else version.path / SCENES_RRD
    if out.suffix != ".rrd":
        raise ArgumentError(f"--out {args.out!r} must name a .rrd file (e.g. scenes.rrd)")
    if args.out:
        check_output(out.parent, "--out")
    print(f"wrote {write_scene_recording(version, out, args.scenes)}")
    return 0
