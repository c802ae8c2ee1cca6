"""Closed-loop evaluation: fly the trained policy (and baselines) in the live simulator.

    python training/evaluate.py --checkpoint runs/ec-efficientnet_b0-depth/best.pt --episodes 500 --steps 10
    python training/evaluate.py --checkpoint … --scenario urban --start random --policies model,stay,oracle
    python training/evaluate.py --data data/default/latest --policies stay,random,oracle --episodes 20

Episodes use the dataset's validation humans and objects only (never seen in training),
with fresh placements; every policy flies the same episodes from the same start.
Writes <out>/episodes.parquet, summary.json, results.md and curves.png.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

if __package__ in (None, ""):  # `python training/evaluate.py`: make the repo root importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
from tqdm import tqdm  # noqa: E402

from pipelines.config import ConfigError, config_from_dict  # noqa: E402
from pipelines.gallery import render_gallery  # noqa: E402
from pipelines.humans import HumanPack  # noqa: E402
from pipelines.pools import WorkerDied, process_map  # noqa: E402
from pipelines.ray_engine import RayUnavailable, ray_map  # noqa: E402
from pipelines.scenarios import ScenarioError  # noqa: E402
from pipelines.splits import AssetPools, split_assets  # noqa: E402
from pipelines.sweep import scenario_objects  # noqa: E402
from schemas.info import DatasetError, open_version  # noqa: E402
from schemas.tables import EPISODES, SchemaError, write_table  # noqa: E402
from training.checkpoint import CheckpointError, load_checkpoint  # noqa: E402
from training.episodes import START_MODES, EpisodePlan, EpisodeSetup, episode_seed, init_worker, run_episode  # noqa: E402
from training.eval_report import summarise, write_results  # noqa: E402
from training.policies import POLICIES, none_threshold_of  # noqa: E402

USER_ERRORS = (DatasetError, SchemaError, CheckpointError, ConfigError, ScenarioError, RayUnavailable, WorkerDied)


class EvalError(ValueError):
    """The evaluation request is invalid (the message says why)."""


def get_args_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", help="a train.py checkpoint (best.pt); needed for the 'model' policy")
    p.add_argument("--data", help="dataset version (default: the one the checkpoint was trained on)")
    p.add_argument("--episodes", type=int, default=500, help="(default: %(default)s)")
    p.add_argument("--steps", type=int, default=10, help="moves per episode (default: %(default)s)")
    p.add_argument("--scenario", default=None, help="scenario pack name or *.toml (default: the dataset's)")
    p.add_argument("--start", choices=START_MODES, default="center",
                   help="center: face-aligned start; random: anywhere in the grid; both redraw the placement until the "
                        "start view shows a face (--redraws). any: the centre as drawn, face or not (default: %(default)s)")
    p.add_argument("--redraws", type=int, default=20, help="most placements redrawn per episode for a detected start (default: %(default)s)")
    p.add_argument("--step-size", type=float, default=None, help="metres per move (default: the grid spacing)")
    p.add_argument("--policies", default="model,stay,random,oracle,parallax", help=f"comma list from {sorted(POLICIES)} (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="(default: %(default)s)")
    p.add_argument("--workers", type=int, default=2, help="episode worker processes (default: %(default)s)")
    p.add_argument("--engine", choices=("local", "ray"), default="local",
                   help="local process pool, or Ray actors (local instance, or RAY_ADDRESS) (default: %(default)s)")
    p.add_argument("--out", default=None, help="output folder (default: runs/eval/<scenario>-<run>)")
    p.add_argument("--no-progress", action="store_true")
    return p


def build_setup(args: argparse.Namespace) -> tuple[EpisodeSetup, dict]:
    policies = tuple(p.strip() for p in args.policies.split(",") if p.strip())
    unknown = [p for p in policies if p not in POLICIES]
    if unknown or not policies:
        raise EvalError(f"unknown policies {unknown}; choose from {sorted(POLICIES)}")
    if args.episodes < 1 or args.steps < 1 or args.workers < 1:
        raise EvalError("--episodes, --steps and --workers must be >= 1")
    if not 0 <= args.redraws <= 1000:
        raise EvalError(f"--redraws {args.redraws} is out of range; must be between 0 and 1000")
    state = load_checkpoint(Path(args.checkpoint)) if args.checkpoint else None
    if "model" in policies and state is None:
        raise EvalError("the 'model' policy needs --checkpoint (or leave it out of --policies)")
    data = args.data or (state["config"]["data"] if state else None)
    if data is None:
        raise EvalError("pass --data <version dir> (or --checkpoint, whose dataset is used)")
    version = open_version(data)
    if state and state["dataset_version"] != version.info.version:
        raise EvalError(f"the checkpoint was trained on {state['dataset_version']}, not {version.info.version}; pass its --data")
    info = version.info
    overrides = [f'scene.scenario="{args.scenario}"'] if args.scenario else []
    config = config_from_dict(info.config, overrides)
    gallery = render_gallery(HumanPack(config.humans_dir()), config)
    humans = info.splits["humans"]
    if config.scenario_pack().name == config_from_dict(info.config).scenario_pack().name:
        objects = info.splits["objects"]
    else:  # another scenario: its own objects, split as a sweep would, keeping the held-out half
        objects = split_assets(gallery.identity, sorted(scenario_objects(config)), config.splits, config.dataset.seed).objects
    pools = AssetPools(humans={"train": humans["train"], "val": humans["val"]}, objects=objects, identity=gallery.identity)
    threshold = none_threshold_of(info.labels.get(state["label_column"], {}).get("spec", {})) if state else 0.0
    setup = EpisodeSetup(config=config, gallery=gallery, pools=pools, policies=policies, steps=args.steps,
                         step_size=args.step_size or config.grid.spacing, start=args.start, checkpoint=args.checkpoint,
                         soft=threshold > 0, none_threshold=threshold, max_redraws=args.redraws)
    return setup, {"dataset": info.version, "data": str(version.path), "label_column": state["label_column"] if state else None}


def main(args: argparse.Namespace) -> int:
    setup, meta = build_setup(args)
    scenario = setup.config.scenario_pack().name
    run = Path(args.checkpoint).parent.name if args.checkpoint else "baselines"
    out = Path(args.out or f"runs/eval/{scenario}-{run}")
    out.mkdir(parents=True, exist_ok=True)
    plans = [EpisodePlan(i, episode_seed(args.seed, i)) for i in range(args.episodes)]
    rows: list[dict] = []
    with tqdm(total=len(plans), unit="episode", desc=f"eval {scenario}", disable=args.no_progress) as bar:
        if args.engine == "ray":
            for result in ray_map(init_worker, (setup,), run_episode, plans, args.workers):  # ordered as well
                rows += result
                bar.update(1)
        elif args.workers == 1:
            init_worker(setup)
            for plan in plans:
                rows += run_episode(plan)
                bar.update(1)
        else:
            for result in process_map(init_worker, (setup,), run_episode, plans, args.workers, ordered=True):
                rows += result  # ordered: same table whatever the worker count
                bar.update(1)
    table = EPISODES.from_rows(rows)
    write_table(table, out / "episodes.parquet", EPISODES)
    summary = {**meta, "scenario": scenario, "start": args.start, "max_redraws": setup.max_redraws if args.start != "any" else 0,
               "step_size": setup.step_size, "seed": args.seed, "checkpoint": args.checkpoint, **summarise(table)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    write_results(summary, out, f"closed loop, scenario {scenario}, start {args.start}, {meta['dataset']}")
    print((out / "results.md").read_text())
    print(f"wrote {out}")
    return 0


def cli(argv: list[str] | None = None) -> int:
    try:
        torch.set_num_threads(1)
        return main(get_args_parser().parse_args(argv))
    except (EvalError, *USER_ERRORS) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(cli())
