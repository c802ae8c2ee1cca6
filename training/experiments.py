"""`make experiments`: the thesis's 8 trainings (4 label methods x with/without depth head), the exact plan's 2,
and two-view rows (the previous crop and move as input), one table.

    python -m training.experiments --data /tmp/policy-data/policy/latest --max-steps 600 --episodes 100
    python -m training.experiments --data data/smoke/latest --max-steps 2 --episodes 2 --backbone resnet18

Each configuration trains with the chosen recipe (training/recipes/book.py; default the CPU one)
on the same fixed budget of optimiser steps, into <out>/<labels>-<depth|nodepth>/; its
replay gain on the recorded val grids is the trainer's selection replay (or a replay run
when the recipe selects by loss), then it is flown live. The live baselines (stay, oracle,
parallax, random) fly the same episodes once, so each row's live score is compared with them
paired (mean difference and 95 % bootstrap interval over episodes). Two-view rows
(`--two-view`, default ec and plan) train without the depth head. The comparison goes to
<out>/results.md (beside the thesis's table) and <out>/results.json.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, replace

from core.cli import ArgumentParser, run
from core.errors import ArgumentError
from core.settings import add_options, option, settings_of
from training.recipes.book import RECIPES, Recipe

METHODS = ("ds", "ir", "ss", "ec", "plan")  # the label columns of the matrix, by default
LABEL_RECIPES = [name for name, recipe in RECIPES.items() if isinstance(recipe, Recipe)]  # the ones that train on label columns


@dataclass(frozen=True)
class ExperimentSettings:
    data: str = option("data/default/latest", "dataset version folder")
    labels: str = option(",".join(METHODS), "comma list of label columns")
    two_view: str = option("ec,plan", "comma list of label columns also trained with two views, no depth head ('' for none)")
    recipe: str = option("cpu", "HydraNet training recipe (trial nets have their own matrix: scripts/trials.sh)",
                         choices=tuple(sorted(LABEL_RECIPES)))
    backbone: str | None = option(None, "override the recipe's backbone", show_default=False)
    max_steps: int = option(600, "optimiser steps per configuration")
    batch_size: int | None = option(None, "override the recipe's batch size", show_default=False)
    episodes: int = option(100, "live episodes per configuration, 0 = no live runs")
    steps: int = option(10, "moves per replay walk and live episode")
    eval_workers: int = option(2)
    seed: int = option(0)
    device: str = option("auto")
    out: str = option("runs/experiments")


SETTINGS = ExperimentSettings


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-experiments", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    return add_options(p, ExperimentSettings)


def check_args(args) -> list[str]:
    """Every argument checked before the first stage writes; the label columns to train."""
    from schemas.info import check_output, open_version
    from training.net.backbones import BACKBONES
    from training.train import DEVICE

    rules = [("--max-steps", args.max_steps, 1 <= args.max_steps <= 10**7, "between 1 and 10000000"),
             ("--batch-size", args.batch_size, args.batch_size is None or 1 <= args.batch_size <= 4096, "between 1 and 4096"),
             ("--episodes", args.episodes, 0 <= args.episodes <= 10**6, "between 0 and 1000000"),
             ("--steps", args.steps, 1 <= args.steps <= 1000, "between 1 and 1000"),
             ("--eval-workers", args.eval_workers, 1 <= args.eval_workers <= 256, "between 1 and 256"),
             ("--seed", args.seed, args.seed >= 0, ">= 0"),
             ("--device", args.device, DEVICE.fullmatch(args.device) is not None, "auto, cpu, cuda or cuda:N"),
             ("--backbone", args.backbone, args.backbone is None or args.backbone in BACKBONES, f"one of {sorted(BACKBONES)}")]
    for flag, value, ok, allowed in rules:
        if not ok:
            raise ArgumentError(f"{flag} {value!r} is out of range; must be {allowed}")
    columns = [m.strip() for m in args.labels.split(",") if m.strip()]
    two_view = [m.strip() for m in args.two_view.split(",") if m.strip()]
    if not columns:
        raise ArgumentError(f"--labels {args.labels!r} names no label column; e.g. --labels {','.join(METHODS)}")
    check_output(args.out, "--out")
    version = open_version(args.data)
    unknown = [c for c in columns + two_view if c not in version.info.labels]
    if unknown:
        raise ArgumentError(f"--labels: {version.path} has no label column {unknown[0]!r} (it has {sorted(version.info.labels)}); "
                            "run `make labels METHOD=all` or pick another")
    return columns, two_view


def execute(args: argparse.Namespace | ExperimentSettings) -> int:
    args = settings_of(ExperimentSettings, args)
    recipe = RECIPES[args.recipe]
    recipe = replace(recipe, **{k: v for k, v in (("backbone", args.backbone), ("batch_size", args.batch_size)) if v is not None})
    columns, two_view = check_args(args)
    from training.recipes.matrix import run_matrix

    return run_matrix(args, recipe, columns, two_view)


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
