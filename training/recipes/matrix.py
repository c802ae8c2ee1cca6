"""`make experiments`' stages: live baselines once, each label column x depth head (and two views) trained on one step
budget, replayed and flown live, then one table (results.md, results.json).

    from training.recipes.matrix import run_matrix
    run_matrix(settings, recipe, columns=["ec", "plan"], two_view=["ec"])   # settings: training.experiments.ExperimentSettings
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from core.errors import UserError
from core.files import json_text, write_text_atomic
from core.stats import interval_text, paired_rows
from training import evaluate, replay, train
from training.live.compare import merge
from training.recipes.policy import stage

THESIS = {  # docs/method.md §6: final verification score (%) after 10 steps, ref's filtered episodes
    ("ds", False): "94.04 ± 3.96", ("ds", True): "94.06 ± 4.10", ("ir", False): "92.41 ± 5.20", ("ir", True): "91.84 ± 5.63",
    ("ss", False): "93.32 ± 4.72", ("ss", True): "92.40 ± 5.31", ("ec", False): "93.68 ± 4.57", ("ec", True): "94.87 ± 3.96",
}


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


def run_matrix(args, recipe, columns: list[str], two_view: list[str]) -> int:
    """Every configuration of the matrix (finished runs are kept), then the table; `args`: an ExperimentSettings."""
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
