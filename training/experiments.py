"""`make experiments`: the thesis's 8 trainings (4 label methods x with/without depth head), the exact plan's 2,
and two-view rows (the previous crop and move as input), one table.

    python -m training.experiments --data /tmp/policy-data/policy/latest --max-steps 600 --episodes 100
    python -m training.experiments --data data/smoke/latest --max-steps 2 --episodes 2 --backbone resnet18

Each configuration trains with the chosen recipe (training/recipe.py; default the CPU one)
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
import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path

from core.cli import ArgumentParser, run
from core.errors import ArgumentError, UserError
from core.files import json_text, write_text_atomic
from core.settings import add_options, option, settings_of
from core.stats import interval_text, paired_rows
from training import evaluate, replay, train
from training.compare import merge
from training.recipe import RECIPES, Recipe, stage

LABEL_RECIPES = [name for name, recipe in RECIPES.items() if isinstance(recipe, Recipe)]  # the ones that train on label columns

METHODS = ("ds", "ir", "ss", "ec", "plan")
THESIS = {  # docs/method.md §6: final verification score (%) after 10 steps, ref's filtered episodes
    ("ds", False): "94.04 ± 3.96", ("ds", True): "94.06 ± 4.10", ("ir", False): "92.41 ± 5.20", ("ir", True): "91.84 ± 5.63",
    ("ss", False): "93.32 ± 4.72", ("ss", True): "92.40 ± 5.31", ("ec", False): "93.68 ± 4.57", ("ec", True): "94.87 ± 3.96",
}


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


class StageFailed(UserError):
    """A stage of the matrix (training, replay, live) exited with an error; it printed why."""


def must(code: int, what: str) -> None:
    if code != 0:
        raise StageFailed(f"experiments: {what} failed (exit {code}); fix what it printed and rerun (finished runs are kept)")


def row_seconds(run_dir: Path) -> float:
    """Training wall time of a run (all its epochs, also across resumes)."""
    return sum(json.loads(line)["seconds"] for line in (run_dir / "metrics.jsonl").read_text().splitlines())


def final_row(run_dir: Path) -> dict:
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()][-1]


def detected(summary_path: Path) -> dict:
    """Replay stats of the detected interior starts."""
    return json.loads(summary_path.read_text())["results"]["interior"]["detected"]


def live_final(summary_path: Path) -> dict[str, dict]:
    summary = json.loads(summary_path.read_text())
    return {name: p["unfiltered"][-1] for name, p in summary["policies"].items()}


def run_config(args, recipe, labels: str, depth: bool, out: Path, baselines: dict | None, replayed: dict, views: int = 1) -> dict:
    name = f"{labels}-{'depth' if depth else 'nodepth'}" + ("-2view" if views == 2 else "")
    run_dir = out / name
    config = replace(recipe, labels=labels, depth=depth, epochs=10**6, views=views)  # the step budget ends each run
    settings = config.train_settings(data=args.data, max_steps=args.max_steps, seed=args.seed, device=args.device, out=str(out),
                                     name=name, no_progress=True,
                                     resume=(run_dir / "last.pt").exists())  # a rerun continues (or confirms) each configuration
    print(f"== {name}", flush=True)
    must(train.execute(settings), f"training {name}")
    checkpoint = str(run_dir / "best.pt")
    row = final_row(run_dir)
    if "val_replay_gain" in row:  # the trainer's selection replay: the same walks as `replay.py --policies stay,model`
        model_gain = row["val_replay_gain"]
    else:
        must(stage(replay, checkpoint=checkpoint, policies="stay,model", steps=args.steps, out=str(run_dir / "replay"),
                   no_progress=True), f"replay of {name}")
        model_gain = detected(run_dir / "replay" / "summary.json")["model"]["gain_over_stay"]
    result = {"labels": labels, "depth_head": depth, "views": views, "steps": row["step"], "train_seconds": round(row_seconds(run_dir), 1),
              "val_loss": round(row["val_total"], 4), "val_agree_h": round(row["val_agree_h"], 4),
              "val_agree_v": round(row["val_agree_v"], 4), "replay_model_gain": model_gain,
              "replay_labels_gain": replayed[f"labels:{labels}"]["gain_over_stay"], "replay_parallax_gain": replayed["parallax"]["gain_over_stay"]}
    result["parallax_agree_h"], result["parallax_agree_v"] = replayed["agreement"][labels]["h"], replayed["agreement"][labels]["v"]
    result["replay_fraction_of_labels"] = result["replay_model_gain"] / result["replay_labels_gain"] if result["replay_labels_gain"] > 0 else None
    if args.episodes and baselines is not None:
        must(stage(evaluate, checkpoint=checkpoint, episodes=args.episodes, steps=args.steps, policies="model,stay",
                   seed=args.seed, workers=args.eval_workers, out=str(run_dir / "eval"), no_progress=True),
             f"live evaluation of {name}")
        live = live_final(run_dir / "eval" / "summary.json")
        stay, oracle = live["stay"]["score_mean"], baselines["oracle"]["score_mean"]
        result.update(live_final_score=live["model"]["score_mean"], live_final_std=live["model"]["score_std"],
                      live_gain=live["model"]["score_mean"] - stay, live_face_lost=live["model"]["face_lost_rate"],
                      live_stay_face_lost=live["stay"]["face_lost_rate"],
                      live_fraction_of_oracle=(live["model"]["score_mean"] - stay) / (oracle - stay) if oracle > stay else None)
        finals, _ = merge([str(out / "baselines"), f"model={run_dir / 'eval'}:model"])  # refuses other episodes
        paired = paired_rows(finals, seed=args.seed)["model"]
        result.update(live_vs_parallax=paired.get("parallax"), live_vs_oracle=paired.get("oracle"))
    return result


def fmt(value, pattern: str, scale: float = 1.0) -> str:
    return "-" if value is None else pattern.format(scale * value)


def write_results(args, recipe, results: list[dict], baselines: dict | None, out: Path) -> None:
    lines = [f"# Experiment matrix: label methods x depth head, and two views, {args.recipe} recipe", "",
             f"Data `{args.data}`; {recipe.backbone} at {recipe.input_size[0]}x{recipe.input_size[1]}, batch {recipe.batch_size}, "
             f"lr {recipe.lr} ({recipe.schedule}), **{args.max_steps} optimiser steps per configuration** "
             f"({args.max_steps * recipe.batch_size} samples), best.pt by {recipe.select}. Replay: detected interior starts of the "
             f"val grids, {args.steps} steps. Live: {args.episodes} episodes x {args.steps} steps, centre starts with a detected face, "
             "val humans and objects, unfiltered.", "",
             "| labels | depth head | views | val agreement h / v (parallax) | replay gain (pts) | of labels' gain | live final score (%) | live gain (pts) "
             "| of oracle's gain | live − parallax (pts, 95 % CI) | live − oracle (pts, 95 % CI) | face lost (model / stay) | thesis final score (%) | train s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(
            f"| {r['labels']} | {'yes' if r['depth_head'] else 'no'} | {r.get('views', 1)} | {r['val_agree_h']:.3f} / {r['val_agree_v']:.3f} "
            f"({fmt(r['parallax_agree_h'], '{:.3f}')} / {fmt(r['parallax_agree_v'], '{:.3f}')}) | "
            f"{100 * r['replay_model_gain']:+.2f} (labels {100 * r['replay_labels_gain']:+.2f}, parallax {100 * r['replay_parallax_gain']:+.2f}) | "
            f"{fmt(r['replay_fraction_of_labels'], '{:.2f}')} | "
            f"{fmt(r.get('live_final_score'), '{:.2f}', 100)}{fmt(r.get('live_final_std'), ' ± {:.2f}', 100) if r.get('live_final_std') is not None else ''} | "
            f"{fmt(r.get('live_gain'), '{:+.2f}', 100)} | {fmt(r.get('live_fraction_of_oracle'), '{:.2f}')} | "
            f"{interval_text(r.get('live_vs_parallax'))} | {interval_text(r.get('live_vs_oracle'))} | "
            f"{fmt(r.get('live_face_lost'), '{:.1f}', 100)} / {fmt(r.get('live_stay_face_lost'), '{:.1f} %', 100)} | "
            f"{THESIS.get((r['labels'], r['depth_head']), '-') if r.get('views', 1) == 1 else '-'} | {r['train_seconds']:.0f} |")
    if baselines:
        lines += ["", "Live baselines on the same episodes (final score %, unfiltered): " +
                  ", ".join(f"{n} {100 * b['score_mean']:.2f} ± {100 * b['score_std']:.2f} (face lost {100 * b['face_lost_rate']:.1f} %)"
                            for n, b in baselines.items()) + "."]
    lines += ["", "The thesis column is ref's number: 500 episodes, 15 cm moves in 1 cm steps, episodes that lost the face "
              "dropped, a GPU-trained EfficientNet-B0 at 160x128 on its own data; it is not measured on the same episodes."]
    write_text_atomic(out / "results.md", "\n".join(lines) + "\n")
    write_text_atomic(out / "results.json", json_text({"data": args.data, "recipe": args.recipe, "max_steps": args.max_steps,
                                                       "episodes": args.episodes, "baselines": baselines, "results": results}))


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
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    baselines = None
    if args.episodes:
        if not (out / "baselines" / "summary.json").is_file():
            must(stage(evaluate, data=args.data, episodes=args.episodes, steps=args.steps, policies="stay,random,oracle,parallax",
                       seed=args.seed, workers=args.eval_workers, out=str(out / "baselines"), no_progress=True),
                 "live baselines")
        baselines = live_final(out / "baselines" / "summary.json")
    if not (out / "replay-baselines" / "summary.json").is_file():  # the label columns and parallax: the same for every run
        must(stage(replay, data=args.data, steps=args.steps, out=str(out / "replay-baselines"), no_progress=True),
             "replay of the baselines")
    replayed = detected(out / "replay-baselines" / "summary.json")
    replayed["agreement"] = json.loads((out / "replay-baselines" / "summary.json").read_text())["agreement"]["parallax"]
    results = [run_config(args, recipe, labels, depth, out, baselines, replayed)
               for labels in columns for depth in (True, False)]
    results += [run_config(args, recipe, labels, False, out, baselines, replayed, views=2) for labels in two_view]
    write_results(args, recipe, results, baselines, out)
    print((out / "results.md").read_text())
    print(f"wrote {out / 'results.md'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
