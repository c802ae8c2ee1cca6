"""`make policy`: from a dataset config to a flown policy, each stage resumed or skipped when done.

    python -m training.recipe                                   # the trial recipe on configs/policy.toml, data under data/
    python -m training.recipe --out /tmp/policy-data --runs /tmp/runs
    python -m training.recipe --recipe cpu                      # HydraNet on plan labels (the recipe before issue 31)
    python -m training.recipe --recipe thesis --epochs 100      # the thesis configuration (a GPU job)

Stages of `trial` (the default, measured best in docs/results.md, "Depth in, move values out"):
sweep (only if the version is missing; an unfinished sweep resumes) -> train + replay (a trial net
on the RGB-D crop, the face pipeline's outputs and the moves left, exact first-move targets; skipped when
runs/<name>/trial.pt is there) -> live closed-loop evaluation. Stages of `cpu` and `thesis`:
sweep -> labels (only if a column is missing or stale) -> train (resumes runs/<name>/last.pt)
-> replay on the val grids -> live closed-loop evaluation. Each stage's wall time goes to
runs/<name>/cost.json, so the cost table of docs/results.md can be re-measured with one command.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

from core.cli import ArgumentParser, run
from core.settings import add_options, option, settings_of
from training.recipes.book import RECIPES


@dataclass(frozen=True)
class PolicySettings:
    recipe: str = option("trial", choices=tuple(sorted(RECIPES)))
    config: str = option("configs/policy.toml", "dataset config to sweep if missing")
    out: str = option("data", "dataset root")
    runs: str = option("runs", "runs root")
    name: str = option("policy", "run folder name")
    labels: str | None = option(None, "label column of the cpu and thesis recipes (default: the recipe's; cpu: plan, thesis: ec)",
                                show_default=False)
    views: int | None = option(None, "override the recipe's input views", choices=(1, 2), show_default=False)
    seed: int | None = option(None, "training seed (default: 0)", show_default=False)
    epochs: int | None = option(None, "override the recipe's epochs", show_default=False)
    episodes: int | None = option(None, "override the recipe's live episodes (300)", show_default=False)
    no_live: bool = option(False, "stop after replay (no live evaluation)")


SETTINGS = PolicySettings


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-policy", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, PolicySettings)


def execute(args: argparse.Namespace | PolicySettings) -> int:
    from training.recipes.policy import run_policy

    return run_policy(settings_of(PolicySettings, args))


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
