"""`activeface-humans`: rebuild the thesis's human pack from its public repository.

    git clone https://github.com/Loufakis/active-perception-face-recognition thesis
    activeface-humans --from thesis --out ~/humans      # then assets.humans = "~/humans" (or ACTIVEFACE_HUMANS)
    activeface-humans --hash ../shared/assets/humans     # a pack's hash, to check it is the thesis pack
    activeface-humans --warm                            # build anny's model cache once (make setup does)

From the thesis repository (a full clone or a partial snapshot), only the files listed in
pipelines/assets/thesis_pack.json are read, each checked by its git blob id: the result is the
thesis pack behind the project's thesis-pack versions, byte for byte (pack hash printed and
checked). `--all` converts every PROTO and texture there instead: another pack, other version ids.
The result is research-only: the source repository carries no licence (docs/humans.md).
The default human source needs none of this: identities generated with anny (`humans.source`).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from core.cli import ArgumentParser, run
from core.errors import ArgumentError
from core.files import new_folder
from core.settings import add_options, option, settings_of
from pipelines.assets.humans import HumanPack
from pipelines.assets.proto import ProtoError, ThesisSource, convert_protos, protos_folder
from schemas.info import check_output


@dataclass(frozen=True, kw_only=True)
class HumanSettings:
    source: Path | None = option(None, "a checkout of the thesis repository (or its Webots_Files/protos folder)", flag="--from",
                                 show_default=False)
    out: Path | None = option(None, "pack folder to write (must not exist or be empty)", show_default=False)
    warm: bool = option(False, "instead: build anny's model cache for generated identities (minutes once, then ~/.cache/anny)")
    all: bool = option(False, "convert every PROTO and texture of the checkout, not only the thesis pack's files (another pack)")
    hash: Path | None = option(None, "instead: print the pack hash of a pack folder and exit", metavar="PACK", show_default=False)
    quiet: bool = option(False, "do not print one line per character")


SETTINGS = HumanSettings


def get_args_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="activeface-humans",
        description="Convert the thesis's Webots PROTO humans (Webots_Files/protos of "
                    "github.com/Loufakis/active-perception-face-recognition) into the human pack format the "
                    "sweep reads (assets.humans = OUT). Research-only: the source carries no licence.")
    return add_options(parser, HumanSettings)


def execute(args: argparse.Namespace | HumanSettings) -> int:
    args = settings_of(HumanSettings, args)
    if args.warm or args.hash:
        if args.source or args.out or (args.warm and args.hash):
            raise ArgumentError("--warm and --hash take no --from, --out or each other")
        if args.hash:
            pack = HumanPack(args.hash)
            thesis = ThesisSource.load().pack_hash
            print(f"{pack.pack_hash}  {args.hash} ({len(pack.ids)} humans; "
                  f"{'the thesis pack' if pack.pack_hash == thesis else 'not the thesis pack ' + thesis[:12]})")
            return 0
        from pipelines.assets.generated import warm

        print(f"anny model ready ({warm():.0f} s)")
        return 0
    if args.source is None or args.out is None:
        raise ArgumentError("pass --from <thesis checkout> and --out <new folder> (or --warm, --hash)")
    if not args.source.is_dir():
        raise ArgumentError(f"--from {str(args.source)!r} is not a folder; pass a checkout of the thesis repository")
    protos = protos_folder(args.source)
    out = args.out.expanduser()
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ArgumentError(f"--out {str(args.out)!r} exists and is not an empty folder; pass a new folder")
    check_output(out, "--out")
    thesis = ThesisSource.load()
    source = None if args.all or not thesis.recognises(protos) else thesis
    if source:
        source.check(protos)
    with new_folder(out.parent), tempfile.TemporaryDirectory(prefix=".humans-", dir=out.parent) as tmp:  # whole or not at all
        staged = Path(tmp) / "pack"
        metas = convert_protos(protos, staged, log=(lambda m: None) if args.quiet else print, source=source)
        pack = HumanPack(staged)
        pack.load(metas[0]["human"])  # the sweep's own reader accepts the result
        pack_hash = pack.pack_hash
        if source and pack_hash != source.pack_hash:
            raise ProtoError(f"the converted pack's hash {pack_hash[:12]} is not the thesis pack's {source.pack_hash[:12]}: "
                             "this build converts differently (Pillow or numpy version?); report it with `pip freeze`")
        if out.exists():
            out.rmdir()
        shutil.move(str(staged), out)
    which = ("the thesis pack (same hash as the project's thesis-pack versions)" if source else
             "not the thesis pack: " + ("--all read every file" if args.all else "these are not the thesis repository's files"))
    print(f"wrote {len(metas)} humans to {out}, pack hash {pack_hash[:12]}: {which} (research-only: see docs/humans.md); "
          f"use it with assets.humans = {str(out)!r}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
