"""Compare policies flown in separate live evaluations of the same episodes, paired, with seeds pooled.

    activeface-compare runs/baselines/eval plan-s0=runs/plan-s0/eval:model plan-s1=runs/plan-s1/eval:model \\
        --seeds plan=plan-s0,plan-s1 --out runs/compare/plan

Each source is an evaluation folder (episodes.parquet + summary.json): `DIR` takes all its
policies under their own names, `NAME=DIR:POLICY` takes one policy under a new name. The
sources must have flown the same episodes (dataset, seed, start, steps, episode count and
scenario in summary.json; a policy that two sources share must score alike on every
episode), so baselines are flown once and each model after it. `--seeds NAME=A,B,C` pools
models trained with different seeds: the table shows each seed, the mean ± sd across seeds,
and NAME, the per-episode mean of the seeds' final scores, compared paired like the rest.
Writes <out>/results.md and summary.json.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from core.cli import ArgumentParser, run
from core.files import json_text, write_text_atomic
from core.settings import add_options, option, settings_of
from schemas.info import check_output


@dataclass(frozen=True, kw_only=True)
class CompareSettings:
    sources: list[str] = option(help="DIR (all its policies) or NAME=DIR:POLICY (one, renamed)", positional=True)
    seeds: list[str] = option([], "pool policies trained with other seeds (repeatable)", repeat=True, metavar="NAME=A,B,C",
                              show_default=False)
    seed: int = option(0, "bootstrap seed")
    out: str = option(help="output folder")


SETTINGS = CompareSettings


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-compare", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, CompareSettings)


def execute(args: argparse.Namespace | CompareSettings) -> int:
    from training.live.compare import compare

    args = settings_of(CompareSettings, args)
    check_output(args.out, "--out")
    summary, markdown = compare(args.sources, args.seeds, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "summary.json", json_text(summary))
    write_text_atomic(out / "results.md", markdown)
    print(markdown)
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
