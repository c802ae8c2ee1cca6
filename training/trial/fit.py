"""One trial: fit a trial net on a version's cached crops and exact move values, replay it, iterate on-policy.

    from training.trial.fit import TrialSettings, run_trial
    record = run_trial(TrialSettings(data="/data/policy/latest", out="runs/trials/rgbd-value-s0"))

Training samples are the train split's detected cells (every cell with a stored crop when
`acts_when_lost`), each labelled by the dynamic programme over its recorded grid
(training.trial.targets). After the first fit, each on-policy iteration (DAgger) walks the learner
over the train grids from every start it acts on, adds a random draw of the cells it visits (once
per visit, at most as many as the first pool held; the grids give the expert's answer there for
free) and trains on for `dagger_epochs` passes of the first pool's size drawn from the aggregate,
so an iteration costs what an epoch does. Every iteration is replayed on the val grids
(training.trial.replay) and recorded.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from core.seeds import TRIAL_HOLDOUT, TRIAL_ORDER, TRIAL_VISITS
from schemas.info import DatasetVersion, open_version
from training.offline.walks import Grids, load_grids, starts, walk
from training.trial.cache import CropCache, crop_cache
from training.trial.margin import tune_last_margin
from training.trial.net import Inputs, TrialNet, save_trial
from training.trial.replay import REPLAY_BORDER, ReplayBench, net_policy
from training.trial.settings import TrialArgs, TrialError, TrialSettings
from training.trial.targets import VALUE_SCALE, MoveValues, axes_labels, best_by_left


class SplitData:
    """A split's cached crops with each sample's grid cell and targets."""

    def __init__(self, version: DatasetVersion, split: str, args: TrialArgs, steps: int, workers: int, progress: bool, border: int = 0):
        self.cache: CropCache = crop_cache(version, split, args.size, workers, progress)
        self.grids: Grids = load_grids(version, split, border)
        row = {int(s): i for i, s in enumerate(self.grids.scene_ids)}
        cells = self.cache.cells
        self.s = np.array([row[int(c)] for c in cells[:, 0]], np.int64)
        self.y, self.x = cells[:, 1], cells[:, 2]
        self.detected = self.grids.detected[self.s, self.y, self.x]
        values = MoveValues.of(self.grids.score, steps)
        self.best = values.best[self.s, self.y, self.x]  # the `move` target, and the replay's perfect follower
        self.advantage = self.axes = self.best_left = None  # the other targets, made only when trained on
        if args.reads_left:  # (steps + 1, N): the first move per number of moves to go
            self.best_left = best_by_left(self.grids.score, steps)[:, self.s, self.y, self.x]
        if args.target in ("value", "rank"):
            value = values.value(args.soon_weight)[self.s, self.y, self.x]
            self.advantage = ((value - value.max(1, keepdims=True)) * VALUE_SCALE).astype(np.float32)
        if args.target == "axes":
            h, v = axes_labels(self.grids.score, steps)
            self.axes = np.concatenate([h[self.s, self.y, self.x], v[self.s, self.y, self.x]], 1).astype(np.float32)
        self.acting = np.ones(len(self.s), bool) if args.acts_when_lost else self.detected  # cells the policy decides on
        self.index = np.full(self.grids.shape, -1, np.int64)  # (S, rows, cols) -> sample index, -1 without a stored crop
        self.index[self.s, self.y, self.x] = np.arange(len(self.s))

    def batch(self, index: np.ndarray, inputs: Inputs, left: np.ndarray | None = None) -> tuple[torch.Tensor, torch.Tensor, np.ndarray]:
        """(images, features, the sample indices in the order of those rows) of the samples `index`; `left` (N,): the
        moves to go each sample is shown with (a net that reads `left`)."""
        order = np.sort(index)  # memory-mapped rows read in file order
        return inputs.tensors(np.asarray(self.cache.rgb[order]), np.asarray(self.cache.depth[order]), self.cache.features[order],
                              None if left is None else left[order]) + (order,)


def loss_of(net: TrialNet, out: torch.Tensor, data: SplitData, order: np.ndarray, left: np.ndarray | None = None) -> torch.Tensor:
    target = net.args.target
    if target == "move":
        return F.cross_entropy(out, torch.from_numpy(data.best[order] if left is None else data.best_left[left[order], order]))
    if target == "value":
        return F.smooth_l1_loss(out, torch.from_numpy(data.advantage[order]), beta=0.1)
    if target == "rank":
        soft = torch.softmax(torch.from_numpy(data.advantage[order]) / (VALUE_SCALE * net.args.temperature), 1)
        return F.cross_entropy(out, soft)
    axes = torch.from_numpy(data.axes[order])
    return F.cross_entropy(out[:, :3], axes[:, :3]) + F.cross_entropy(out[:, 3:], axes[:, 3:])


@torch.no_grad()
def outputs_on(net: TrialNet, inputs: Inputs, data: SplitData, steps: int, batch: int = 1024) -> np.ndarray:
    """(steps + 1, N, outputs) the net's raw outputs on every cached sample, row k with k moves to go (row 0 unused), for a
    net that reads `left`; (1, N, outputs) for one that does not. The crops go through the conv body once."""
    net.eval()
    n = len(data.s)
    timed = net.args.reads_left
    out = np.zeros((steps + 1 if timed else 1, n, net.args.outputs), np.float32)
    shown = np.ones(n, np.int64) if timed else None  # a placeholder: each head call below sets its own moves left
    for first in range(0, n, batch):
        images, features, order = data.batch(np.arange(first, min(first + batch, n)), inputs, shown)
        seen = net.look(images)  # the crops once; the head per number of moves left
        for left in range(1, steps + 1) if timed else [0]:
            out[left, order] = net.decide_on(seen, inputs.with_left(features, left) if timed else features).float().numpy()
    return out


def policy_on(net: TrialNet, inputs: Inputs, data: SplitData, settings: TrialSettings, last_margin: float = 0.0):
    """The net as a replay policy over the split's grids (training.trial.replay.net_policy), as the trial flies it."""
    return net_policy(data, net, outputs_on(net, inputs, data, settings.steps), last_margin, settings.avoid_lost)


def visited(data: SplitData, policy, steps: int) -> np.ndarray:
    """Sample indices of the cells `policy` visits walking the split's grids from every start it acts on
    (steps 0 .. steps - 1: where it decides), once per visit."""
    start = starts(data.grids, "interior")
    if not data.acting.all():
        start = start[data.grids.detected[start[:, 0], start[:, 1], start[:, 2]]]
    walks = walk(data.grids, start, policy, steps)
    index = data.index[np.repeat(start[:, 0], steps), walks["gy"][:, :steps].ravel(), walks["gx"][:, :steps].ravel()]
    index = index[index >= 0]
    return index[data.acting[index]]


def train_epochs(net: TrialNet, inputs: Inputs, data: SplitData, pool: np.ndarray, size: int, epochs: int, settings: TrialSettings,
                 first_epoch: int, optimiser, progress_label: str) -> list[dict]:
    """`epochs` passes of `size` samples each, drawn without replacement from `pool` (all of it when it is no larger)."""
    from tqdm import tqdm

    rows = []
    total = epochs * math.ceil(min(size, len(pool)) / settings.batch_size)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, settings.lr, total_steps=total, pct_start=0.15)
    for epoch in range(first_epoch, first_epoch + epochs):
        net.train()
        rng = np.random.default_rng([settings.seed, TRIAL_ORDER, epoch])
        order = pool[rng.permutation(len(pool))[:size]]
        left = rng.integers(1, settings.steps + 1, len(data.s)) if net.args.reads_left else None  # moves to go, drawn per sample
        start, seen, running = time.perf_counter(), 0, 0.0
        chunks = range(0, len(order), settings.batch_size)
        for first in tqdm(chunks, desc=f"{progress_label} epoch {epoch}", unit="batch", disable=not settings.progress, leave=False):
            images, features, index = data.batch(order[first:first + settings.batch_size], inputs, left)
            loss = loss_of(net, net(images, features), data, index, left)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            schedule.step()
            running += float(loss.detach()) * len(index)
            seen += len(index)
        rows.append({"epoch": epoch, "loss": running / max(seen, 1), "samples": seen, "seconds": round(time.perf_counter() - start, 1)})
        print(f"{progress_label} epoch {epoch}: loss {rows[-1]['loss']:.4f}, {seen} samples, {rows[-1]['seconds']} s", flush=True)
    return rows


def held_out_scenes(train: SplitData, settings: TrialSettings) -> np.ndarray | None:
    """The train grid rows left out of the fit to tune the margin on (`margin_holdout` of them, a seeded draw), or None."""
    if not settings.margin_holdout:
        return None
    scenes = len(train.grids.scene_ids)
    if settings.margin_holdout >= scenes:
        raise TrialError(f"--margin-holdout {settings.margin_holdout} leaves nothing to fit: the train split has {scenes} scenes")
    return np.sort(np.random.default_rng([settings.seed, TRIAL_HOLDOUT]).permutation(scenes)[:settings.margin_holdout])


def settle_last_margin(net: TrialNet, inputs: Inputs, train: SplitData, bench: ReplayBench, iterations: list[dict],
                       settings: TrialSettings, held: np.ndarray | None = None) -> dict:
    """Tune the last move's stay margin on the train grids (only the `held` out rows, when given); the last iteration's
    replay becomes the net's with it (what trial.pt flies), the one without kept in the returned record. Nets it does
    not apply to: margin 0."""
    started = time.perf_counter()
    tuned = tune_last_margin(net, train, settings.steps, outputs_on(net, inputs, train, settings.steps), held, settings.avoid_lost)
    if tuned["margin"]:
        last = iterations[-1]
        tuned["without"] = {k: v for k, v in last.items() if isinstance(v, dict)}
        replayed = bench.score(policy_on(net, inputs, bench.val, settings, tuned["margin"]))
        iterations[-1] = {**{k: v for k, v in last.items() if not isinstance(v, dict)}, **replayed}
        print(f"last move's stay margin {tuned['margin']:g} (train walks: {tuned['curve']}); " + bench.line(last["iteration"], replayed),
              flush=True)
    tuned["seconds"] = round(time.perf_counter() - started, 1)
    return tuned


def run_trial(settings: TrialSettings) -> dict:
    """Train, replay and (with `dagger`) iterate; writes <out>/trial.pt (last iteration) and <out>/trial.json."""
    from core.files import json_text, write_text_atomic

    torch.set_num_threads(settings.threads)
    torch.manual_seed(settings.seed)
    clock = time.perf_counter()
    version = open_version(settings.data)
    args = settings.args
    train = SplitData(version, "train", args, settings.steps, settings.workers, settings.progress)
    val = SplitData(version, "val", args, settings.steps, settings.workers, settings.progress, REPLAY_BORDER)
    bench = ReplayBench(val, settings.steps)
    prepared = round(time.perf_counter() - clock, 1)
    held = held_out_scenes(train, settings)
    pool = np.flatnonzero(train.acting if held is None else train.acting & ~np.isin(train.s, held))
    if not len(pool):
        raise TrialError(f"{version.path}: the train split has no cell to learn from (no detected face with a stored crop)")
    inputs = Inputs(args).fit_features(train.cache.features[pool])
    net = TrialNet(args)
    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    iterations, history, epoch, base = [], [], 0, len(pool)
    for iteration in range(settings.dagger + 1):
        started = time.perf_counter()
        optimiser = torch.optim.AdamW(net.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
        epochs = settings.epochs if iteration == 0 else settings.dagger_epochs
        history += train_epochs(net, inputs, train, pool, base, epochs, settings, epoch, optimiser, f"iteration {iteration}")
        epoch += epochs
        trained = time.perf_counter() - started
        replayed = bench.score(policy_on(net, inputs, val, settings))
        iterations.append({"iteration": iteration, "samples": int(len(pool)), "train_seconds": round(trained, 1),
                           "seconds": round(time.perf_counter() - started, 1), **replayed})
        print(bench.line(iteration, replayed), flush=True)
        if iteration < settings.dagger:  # aggregate: at most as many visited states as the first pool held
            visits = visited(train, policy_on(net, inputs, train, settings), settings.steps)
            drawn = np.random.default_rng([settings.seed, TRIAL_VISITS, iteration]).permutation(len(visits))[:base]
            pool = np.concatenate([pool, visits[drawn]])
    margin = settle_last_margin(net, inputs, train, bench, iterations, settings, held) if settings.last_margin else None
    save_trial(out / "trial.pt", net, inputs, version.info.version, str(version.path), history, settings.steps,
               last_margin=margin["margin"] if margin else 0.0, avoid_lost=settings.avoid_lost)
    record = {"settings": settings.to_dict(), "dataset": version.info.version, "data": str(version.path),
              "prepare_seconds": prepared, "seconds": round(time.perf_counter() - clock, 1), "baselines": bench.baselines,
              "iterations": iterations, "history": history, **({"last_margin": margin} if margin else {})}
    write_text_atomic(out / "trial.json", json_text(record))
    return record
