"""The live closed loop behind evaluate.py: episodes set up from a checkpoint and its dataset,
flown on a local or Ray engine, written as tables.

    from training.live.evaluator import evaluate
    evaluate(settings)     # training.live.settings.EvalSettings; writes <out>/episodes.parquet, summary.json, results.md
"""


from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from core.engines import ENGINES
from core.errors import ArgumentError, UserError
from core.files import json_text, write_text_atomic
from schemas.info import check_output, open_version
from schemas.tables import EPISODES, write_table
from training.live.episodes import EpisodePlan, EpisodeSetup, episode_seed, init_worker, run_episode, val_world
from training.live.policies import POLICIES, is_policy_name, make_policy
from training.live.report import summarise, write_results
from training.live.settings import EvalSettings
from training.media.site import write_eval_site
from training.net.checkpoint import load_checkpoint, load_policy_model
from training.policies.moves import none_threshold_of
from training.trial.net import is_trial, trial_state


def build_setup(args: EvalSettings) -> tuple[EpisodeSetup, dict]:
    policies = tuple(p.strip() for p in args.policies.split(",") if p.strip())
    unknown = [p for p in policies if not is_policy_name(p)]
    if unknown or not policies:
        raise ArgumentError(f"unknown policies {unknown}; choose from {sorted(POLICIES)} or name your own as package.module:Name")
    for name in policies:  # fail here, not in a worker: your own policies must import and have decide()
        if ":" in name:
            make_policy(name)
    if not (1 <= args.episodes <= 10**6 and 1 <= args.steps <= 1000 and 1 <= args.workers <= 256):
        raise ArgumentError("--episodes (1 to 1000000), --steps (1 to 1000) and --workers (1 to 256) are out of range")
    if args.seed < 0:
        raise ArgumentError(f"--seed {args.seed} must be >= 0")
    if args.step_size is not None and not (math.isfinite(args.step_size) and 0 < args.step_size <= 1):
        raise ArgumentError(f"--step-size {args.step_size} must be a finite number of metres in (0, 1]")
    if args.out is not None:
        check_output(args.out, "--out")
    if not 0 <= args.media <= min(args.episodes, 1000):
        raise ArgumentError(f"--media {args.media} is out of range; must be between 0 and --episodes ({args.episodes}), at most 1000")
    if not 0 <= args.rerun <= min(args.episodes, 1000):
        raise ArgumentError(f"--rerun {args.rerun} is out of range; must be between 0 and --episodes ({args.episodes}), at most 1000")
    if args.rerun:
        from core.recordings import rerun

        rerun()  # rerun-sdk installed: refused here, before any episode, when it is not
    if not 0 <= args.redraws <= 1000:
        raise ArgumentError(f"--redraws {args.redraws} is out of range; must be between 0 and 1000")
    if "model" in policies and not args.checkpoint:
        raise ArgumentError("the 'model' policy needs --checkpoint (or leave it out of --policies)")
    state = None
    if args.checkpoint and is_trial(args.checkpoint):  # a trial net: checked by loading it here, not first in a worker
        state = trial_state(args.checkpoint)
    elif args.checkpoint:  # read once; with the model policy its weights are fitted here, not first in a worker
        state = load_policy_model(args.checkpoint)[1] if "model" in policies else load_checkpoint(Path(args.checkpoint))
    data = args.data or (state["config"]["data"] if state else None)
    if data is None:
        raise ArgumentError("pass --data <version dir> (or --checkpoint, whose dataset is used)")
    version = open_version(data)
    trained = version  # the version the checkpoint learned from: its label spec says how the model acts
    if state and state["dataset_version"] != version.info.version:
        if not args.transfer:
            raise ArgumentError(f"the checkpoint was trained on {state['dataset_version']}, not {version.info.version}; pass its "
                                "--data (or --transfer to fly it among another human source's val humans)")
        trained = transfer_source(state, version)
    elif args.transfer:
        raise ArgumentError(f"--transfer needs a --data other than the checkpoint's own version {state['dataset_version'] if state else ''}".strip())
    info = version.info
    resolved, gallery, pools = val_world(info, args.scenario)
    config = resolved.config
    spec = state.get("spec") or trained.info.label_spec(state["label_column"]) if state else {}
    threshold = none_threshold_of(spec)
    setup = EpisodeSetup(resolved=resolved, gallery=gallery, pools=pools, policies=policies, steps=args.steps,
                         step_size=args.step_size or config.grid.spacing, start=args.start, checkpoint=args.checkpoint,
                         soft=threshold > 0, none_threshold=threshold, max_redraws=args.redraws,
                         projected_crops=bool(spec.get("label_undetected")))  # a model trained on lost faces acts on them
    return setup, {"dataset": info.version, "data": str(version.path), "label_column": state["label_column"] if state else None,
                   "trained_on": state["dataset_version"] if state else None}


def transfer_source(state: dict, version):
    """The checkpoint's training version, checked to share no humans with `version` (another source)."""
    try:
        trained = open_version(state["config"]["data"])
    except UserError as error:
        raise ArgumentError(f"--transfer: the checkpoint's training version {state['config']['data']} cannot be read ({error}); "
                            "it is needed to check that the val humans are new to the model") from None
    if trained.info.version != state["dataset_version"]:
        raise ArgumentError(f"--transfer: {state['config']['data']} is now {trained.info.version}, not the checkpoint's "
                            f"{state['dataset_version']}")
    if trained.info.assets.humans.hash == version.info.assets.humans.hash:
        raise ArgumentError(f"--transfer: {version.info.version} has the same humans as the checkpoint's training version "
                            f"{trained.info.version}, so its val humans may be ones the model trained on; pass its own --data")
    return trained


RERUN_FILE = "episodes.rrd"  # --rerun: the evaluation's recording ...
RERUN_PARTS = ".rerun-parts"  # ... merged from one part per episode, written by the workers


def evaluate(args: EvalSettings) -> int:
    setup, meta = build_setup(args)
    scenario = setup.resolved.scenario.name
    run = Path(args.checkpoint).parent.name if args.checkpoint else "baselines"
    out = Path(args.out or f"runs/eval/{scenario}-{run}")
    if args.out is None:  # a given --out was checked before any work (build_setup)
        check_output(out, "--out")
    out.mkdir(parents=True, exist_ok=True)
    if args.media:
        setup = replace(setup, media_episodes=args.media, media_dir=str(out / "media"))
    if args.rerun:
        setup = replace(setup, rerun_episodes=args.rerun, rerun_dir=str(out / RERUN_PARTS), rerun_id=f"{meta['dataset']}-eval-seed{args.seed}")
    plans = [EpisodePlan(i, episode_seed(args.seed, i)) for i in range(args.episodes)]
    rows: list[dict] = []
    with tqdm(total=len(plans), unit="episode", desc=f"eval {scenario}", disable=args.no_progress) as bar:
        if args.engine == "local" and args.workers == 1:  # in this process
            init_worker(setup)
            results = map(run_episode, plans)
        else:  # ordered: the same table whatever the engine and worker count
            results = ENGINES[args.engine](init_worker, (setup,), run_episode, plans, args.workers, ordered=True)
        for result in results:
            rows += result
            bar.update(1)
    table = EPISODES.from_rows(rows)
    write_table(table, out / "episodes.parquet", EPISODES)
    summary = {**meta, "scenario": scenario, "start": args.start, "max_redraws": setup.max_redraws if args.start != "any" else 0,
               "step_size": setup.step_size, "seed": args.seed, "checkpoint": args.checkpoint, **summarise(table, args.seed)}
    if args.rerun:
        from core.recordings import merge_recordings
        from training.media.episodes import episode_folder

        parts = [out / RERUN_PARTS / f"{episode_folder(e)}.rrd" for e in range(args.rerun)]
        merge_recordings(parts, out / RERUN_FILE, "activeface-eval", setup.rerun_id)
        (out / RERUN_PARTS).rmdir()
        summary["rerun"] = {"episodes": args.rerun, "file": RERUN_FILE}
    if args.media:
        summary["media"] = {"episodes": args.media, "index": "media/index.html"}
        write_eval_site(out, summary, table)
    write_text_atomic(out / "summary.json", json_text(summary))
    write_results(summary, out, f"closed loop, scenario {scenario}, start {args.start}, {meta['dataset']}")
    print((out / "results.md").read_text())
    print(f"wrote {out}")
    return 0


