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
import json
import re
import sys
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from core.cli import ArgumentParser, run
from core.errors import UserError
from core.files import check_name, json_text, write_text_atomic
from core.settings import add_options, option, settings_of
from schemas.info import INFO_FILE
from schemas.inputs import DEFAULT_POLICY_INPUTS
from training.fit.settings import TrainSettings


@dataclass(frozen=True)
class Recipe:
    backbone: str
    depth: bool
    input_size: tuple[int, int]
    batch_size: int
    lr: float
    schedule: str
    epochs: int
    patience: int
    select: str
    workers: int  # DataLoader workers (and replay decoders)
    labels: str = "ec"
    views: int = 1  # 2: the previous crop and move as well
    episodes: int = 300
    steps: int = 10
    eval_workers: int = 2
    policies: str = "model,stay,random,oracle,parallax"

    def train_settings(self, **run) -> TrainSettings:
        """The trainer's settings for this recipe; `run` adds the run's own (data, out, name, resume, ...)."""
        return TrainSettings(labels=self.labels, backbone=self.backbone, no_depth=not self.depth, input_size=list(self.input_size),
                             batch_size=self.batch_size, lr=self.lr, schedule=self.schedule, epochs=self.epochs,
                             patience=self.patience, select=self.select, workers=self.workers, views=self.views, **run)


@dataclass(frozen=True)
class TrialRecipe:
    """A trial net (training/trial): cached RGB-D crops, a small CNN, exact move values; replayed as it trains."""

    inputs: tuple[str, ...] = DEFAULT_POLICY_INPUTS  # crops, the face pipeline's outputs, the moves left (schemas/inputs.py)
    size: tuple[int, int] = (48, 40)
    target: str = "move"
    epochs: int = 3
    dagger: int = 0
    dagger_epochs: int = 2
    lost: bool = False
    episodes: int = 300
    steps: int = 10
    eval_workers: int = 2
    policies: str = "model,stay,random,oracle,parallax"

    def trial_settings(self, data: str, out: str, seed: int, progress: bool):
        from training.trial.settings import TrialArgs, TrialSettings

        args = TrialArgs(inputs=self.inputs, size=self.size, target=self.target, acts_when_lost=self.lost)
        return TrialSettings(data=data, out=out, args=args, epochs=self.epochs, dagger=self.dagger, dagger_epochs=self.dagger_epochs,
                             steps=self.steps, seed=seed, progress=progress)


RECIPES = {
    # training/trial: measured against the cpu recipe and its variants in docs/results.md ("Depth in, move values out")
    "trial": TrialRecipe(),
    # 2 CPU cores: chosen on measured train speed and 1-epoch replay gain (docs/results.md, "A policy on 2 CPU cores");
    # plan labels, one view: measured side by side against ec and two views (docs/results.md, "Past the oracle")
    "cpu": Recipe(backbone="mobilenet_v3_small", depth=False, input_size=(80, 64), batch_size=64, lr=1e-3,
                  schedule="cosine", epochs=5, patience=5, select="replay", workers=1, labels="plan"),
    # docs/method.md §4-5, unchanged: EfficientNet-B0 + depth head at 160x128, Adam 5e-5, plateau schedule
    "thesis": Recipe(backbone="efficientnet_b0", depth=True, input_size=(160, 128), batch_size=32, lr=5e-5,
                     schedule="plateau", epochs=100, patience=5, select="loss", workers=2),
}


class RecipeError(UserError, ValueError):
    """A stage of the recipe failed or was asked for wrongly (the message names it)."""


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


def stage(module, **values) -> int:
    """A command run in this process on its typed settings (`module.SETTINGS`: its defaults, then `values`), never
    as a command line; its user errors propagate (one `error:` line in all)."""
    unknown = sorted(set(values) - {f.name for f in fields(module.SETTINGS)})
    if unknown:
        raise TypeError(f"{module.__name__} takes no argument {unknown[0]!r}")
    return module.execute(module.SETTINGS(**values))


def run_stage(name: str, cost: dict, call) -> None:
    print(f"== {name}", flush=True)
    start = time.perf_counter()
    code = call()
    cost[name] = round(time.perf_counter() - start, 1)
    if code != 0:
        raise RecipeError(f"stage {name!r} failed (exit {code}); fix what it printed and rerun `make policy` (done stages are kept)")


def check_args(args) -> None:
    """Every argument checked before the first stage writes."""
    from schemas.info import check_output

    check_name(args.name, "--name")
    if args.labels is not None and not re.fullmatch(r"[a-z][a-z0-9_]{0,31}", args.labels):
        raise RecipeError(f"--labels {args.labels!r} is not a label column name (e.g. ec)")
    for flag, value, low, high in (("--epochs", args.epochs, 1, 10**5), ("--episodes", args.episodes, 1, 10**6),
                                   ("--seed", args.seed, 0, 2**63 - 1)):
        if value is not None and not low <= value <= high:
            raise RecipeError(f"{flag} {value} is out of range; must be between {low} and {high}")
    check_output(args.runs, "--runs")
    check_output(args.out, "--out")


def check_label_column(column: str, version_dir: Path) -> None:
    """Refuse, before the sweep, a label column that neither the labels stage makes nor the version holds."""
    from labelers.spec import builtin_specs
    from schemas.info import open_version

    made = sorted(builtin_specs())
    if column in made:
        return
    held = open_version(version_dir).info.labels if (version_dir / INFO_FILE).is_file() else {}
    if column not in held:
        raise RecipeError(f"--labels {column!r}: no such label column; the labels stage makes {made}"
                          + (f" and the version holds {sorted(held)}" if held else "") + "; pick one of them")


def execute(args: argparse.Namespace | PolicySettings) -> int:
    args = settings_of(PolicySettings, args)
    recipe = RECIPES[args.recipe]
    trial = isinstance(recipe, TrialRecipe)
    if trial and (args.labels is not None or args.views is not None):
        raise RecipeError(f"--recipe {args.recipe} learns exact move values from the grids: it takes no --labels or --views")
    recipe = replace(recipe, **{k: v for k, v in (("labels", args.labels), ("epochs", args.epochs), ("episodes", args.episodes),
                                                  ("views", args.views)) if v is not None})
    check_args(args)
    from pipelines.config import load_config

    config = load_config(args.config, [("output.root", args.out)])
    version_dir = config.output_root() / config.dataset.name / "latest"
    run_dir = Path(args.runs) / args.name  # the train stage makes it
    cost: dict[str, float] = {}
    if not trial:
        check_label_column(recipe.labels, version_dir)
    if not (version_dir / INFO_FILE).is_file():
        from pipelines.dataset import build_dataset

        run_stage("sweep", cost, lambda: build_dataset(config, progress=False) and 0)  # the library call, with the typed config
    if trial:
        run_trial_recipe(recipe, args, version_dir, run_dir, cost)
    else:
        run_label_recipe(recipe, args, version_dir, run_dir, cost)
    previous = json.loads((run_dir / "cost.json").read_text()) if (run_dir / "cost.json").is_file() else {}
    stages = {**previous.get("stages", {}), **cost}
    write_text_atomic(run_dir / "cost.json", json_text({"recipe": args.recipe, "settings": asdict(recipe), "stages": stages,
                                                       "total_seconds": round(sum(stages.values()), 1)}))
    print(f"policy: {run_dir} ({', '.join(f'{k} {v:.0f} s' for k, v in cost.items())})")
    return 0


def run_trial_recipe(recipe: TrialRecipe, args, version_dir: Path, run_dir: Path, cost: dict) -> None:
    """train + replay (one trial; done when its trial.pt is there) -> live."""
    from training.trial.fit import run_trial

    settings = recipe.trial_settings(str(version_dir), str(run_dir), args.seed or 0, progress=False)
    if not (run_dir / "trial.pt").is_file():
        run_stage("train", cost, lambda: run_trial(settings) and 0)
    else:
        print(f"== train: {run_dir / 'trial.pt'} is there (delete it to train again)", flush=True)
    if not args.no_live:
        fly(recipe, run_dir / "trial.pt", run_dir, cost, start="any" if recipe.lost else "center")


def run_label_recipe(recipe: Recipe, args, version_dir: Path, run_dir: Path, cost: dict) -> None:
    """labels -> train (HydraNet) -> replay -> live."""
    from labelers import cli as labels
    from labelers.store import check_labels
    from schemas.info import open_version

    version = open_version(version_dir)
    if recipe.labels not in version.info.labels or check_labels(version):
        run_stage("labels", cost, lambda: stage(labels, data=str(version_dir), method="all"))
    from training import replay, train

    settings = recipe.train_settings(data=str(version_dir), out=args.runs, name=args.name, no_progress=True,
                                     resume=(run_dir / "last.pt").is_file(), seed=args.seed or 0)
    run_stage("train", cost, lambda: train.execute(settings))  # typed settings, checked by the trainer's own rules
    checkpoint = str(run_dir / "best.pt")
    run_stage("replay", cost, lambda: stage(replay, checkpoint=checkpoint, out=str(run_dir / "replay"), workers=recipe.workers,
                                            no_progress=True))
    if not args.no_live:
        fly(recipe, checkpoint, run_dir, cost)


def fly(recipe, checkpoint, run_dir: Path, cost: dict, start: str = "center") -> None:
    """The live stage of every recipe: the checkpoint and the baselines on the recipe's episodes, into <run>/eval."""
    from training import evaluate

    run_stage("live", cost, lambda: stage(evaluate, checkpoint=str(checkpoint), episodes=recipe.episodes, steps=recipe.steps,
                                          policies=recipe.policies, workers=recipe.eval_workers, out=str(run_dir / "eval"),
                                          start=start, no_progress=True))


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
