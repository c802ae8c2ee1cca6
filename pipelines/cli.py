"""`make dataset`: sweep scenes into a versioned dataset.

    activeface-dataset --config configs/smoke.toml --workers 2 --out data   # or python -m pipelines.cli
    activeface-dataset --config configs/default.toml --set grid.cols=10 --set grid.rows=10

The last line printed is the path of the version written (also linked as
<out>/<name>/latest). Rerunning the same command resumes an interrupted sweep.
"""

from __future__ import annotations

import argparse
import sys

from core.cli import ArgumentParser, run
from core.errors import UserError
from core.settings import add_options, settings_of
from pipelines.settings import DatasetSettings


class OutputError(UserError, OSError):
    """The output root cannot be written (disk full, read-only, no permission)."""


SETTINGS = DatasetSettings


def get_args_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="activeface-dataset", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(parser, DatasetSettings)


def execute(args: argparse.Namespace | DatasetSettings) -> int:
    """Sweep; the command line's namespace or settings built in code."""
    args = settings_of(DatasetSettings, args)
    overrides: list = list(args.overrides)  # flags become (key, value) pairs: paths stay data, never TOML text
    for key, value in (("output.root", args.out), ("engine.workers", args.workers), ("engine.kind", args.engine),
                       ("assets.humans", args.humans)):
        if value is not None:
            overrides.append((key, value))
    from pipelines.config import load_config
    from pipelines.dataset import build_dataset
    from pipelines.resolved import output_root
    from schemas.info import check_output

    config = load_config(args.config, overrides)
    check_output(output_root(config), "--out (output.root)")
    try:
        path = build_dataset(config, progress=not args.no_progress)
    except OSError as exc:  # disk full, read-only or unwritable output
        where = exc.filename or (args.out or "the output root")
        raise OutputError(f"cannot write {where}: {exc.strerror or exc}; free space or pass a writable --out, "
                          "then rerun the same command (finished scenes are kept)") from exc
    print(path)
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv, interrupted="rerun the same command to resume the sweep")


if __name__ == "__main__":
    sys.exit(main())
