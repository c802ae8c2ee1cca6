"""`make policy`'s stages: sweep (if the version is missing) -> train (+ replay) -> live, each skipped or resumed when done.

    from training.recipes.policy import run_policy
    run_policy(settings)        # settings: training.recipe.PolicySettings; cost per stage -> <runs>/<name>/cost.json
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import asdict, fields, replace
from pathlib import Path

from core.files import check_name, json_text, write_text_atomic
from pipelines.resolved import output_root
from schemas.info import INFO_FILE
from training.recipes.book import RECIPES, Recipe, RecipeError, TrialRecipe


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


def run_policy(args) -> int:
    """Every stage of `args.recipe` (a PolicySettings), cost per stage written to <runs>/<name>/cost.json."""
    recipe = RECIPES[args.recipe]
    trial = isinstance(recipe, TrialRecipe)
    if trial and (args.labels is not None or args.views is not None):
        raise RecipeError(f"--recipe {args.recipe} learns exact move values from the grids: it takes no --labels or --views")
    recipe = replace(recipe, **{k: v for k, v in (("labels", args.labels), ("epochs", args.epochs), ("episodes", args.episodes),
                                                  ("views", args.views)) if v is not None})
    check_args(args)
    from pipelines.config import load_config

    config = load_config(args.config, [("output.root", args.out)])
    version_dir = output_root(config) / config.dataset.name / "latest"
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
    """train + replay (one trial; done when its trial.pt is there) -> (recipe "memory": the memory actor on the grids) -> live."""
    from training.trial.fit import run_trial

    settings = recipe.trial_settings(str(version_dir), str(run_dir), args.seed or 0, progress=False)
    if not (run_dir / "trial.pt").is_file():
        run_stage("train", cost, lambda: run_trial(settings) and 0)
    else:
        print(f"== train: {run_dir / 'trial.pt'} is there (delete it to train again)", flush=True)
    flown = run_dir / "trial.pt"
    if recipe.rl == "memory":
        from training.rl.memory import run_memory
        from training.rl.settings import MemorySettings

        flown = run_dir / "rl" / "memory.pt"
        if not flown.is_file():  # resumable: an interrupted run continues from rl/memory-state.pt
            memory = MemorySettings(data=str(version_dir), checkpoint=str(run_dir / "trial.pt"), out=str(run_dir / "rl"),
                                    seed=args.seed or 0, no_progress=True)
            run_stage("rl", cost, lambda: run_memory(memory) and 0)
        else:
            print(f"== rl: {flown} is there (delete it to train again)", flush=True)
    if not args.no_live:
        fly(recipe, flown, run_dir, cost, start="any" if recipe.lost else "center")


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


