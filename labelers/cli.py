"""`make labels`: materialise label columns of a dataset version.

    activeface-labels --data data/default/latest --method all
    activeface-labels --data data/default/latest --method ds,ec
    activeface-labels --data data/default/latest --spec my_variants/ec_zero.toml
    activeface-labels --data data/default/latest --check      # exit 1 if a column is stale

Re-running replaces the named columns in place (atomically) and keeps the others.
"""

from __future__ import annotations

import argparse
import sys
import time

from core.cli import ArgumentParser, run
from core.files import check_writable
from core.settings import add_options, settings_of
from labelers.settings import LabelSettings
from labelers.spec import check_fits_grid, load_spec, select_specs
from schemas.info import CARD_FILE, LABELS_FILE, open_version
from schemas.tables import check_version_tables

SETTINGS = LabelSettings


def get_args_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="activeface-labels", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(parser, LabelSettings)


def execute(args: argparse.Namespace | LabelSettings) -> int:
    """Label (or check); the command line's namespace or settings built in code (the recipe)."""
    args = settings_of(LabelSettings, args)
    version = open_version(args.data, rewrites=() if args.check else (LABELS_FILE,), check_sums=not args.check)
    check_version_tables(version)  # nothing is written into a version with a bad table
    if args.check:
        from labelers.store import check_labels

        extra = {s.name: s for s in (load_spec(p) for p in args.spec)}
        problems = check_labels(version, extra)
        for problem in problems:
            print(f"stale: {problem}")
        if not problems:
            print(f"labels up to date: {version.path}")
        return 1 if problems else 0
    specs = select_specs(args.method, args.spec)
    check_writable(version.path, "--data")  # a read-only version is refused before labelling
    for name, spec in specs.items():
        check_fits_grid(spec, version.info.grid.cols, version.info.grid.rows, f"label spec {name!r}")
    from labelers.store import apply_specs, read_scores

    start = time.perf_counter()
    table = apply_specs(version, specs)
    print(f"labelled {table.num_rows} cells with {', '.join(specs)} in {time.perf_counter() - start:.2f} s")
    version = open_version(version.path)
    for name in specs:
        balance = version.info.labels[name].class_balance
        summary = "; ".join(f"{split} h {_fmt(b['h'])} v {_fmt(b['v'])}" for split, b in balance.items())
        print(f"  {name}: {summary}")
    if not args.no_figures:
        from labelers.figures import write_label_figures

        for path in write_label_figures(version, table, read_scores(version)):
            print(f"  figure {path}")
    if version.file(CARD_FILE).exists():  # `make labels` refreshes the card after this command
        print(f"  card: README.md shows the old label statistics; `activeface-card card --data {version.path}` refreshes it")
    print(version.path)
    return 0


def _fmt(fractions: dict) -> str:
    return "/".join(f"{100 * fractions[c]:.0f}" for c in ("negative", "none", "positive")) + "%"


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
