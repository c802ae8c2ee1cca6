"""The replay engine: policies walked over a version's recorded score grids (behind `activeface-replay`).

    from training.offline.engine import replay, build_policies, ReplaySelection
    summary, table, meta = replay(version, ["stay", "grid-oracle", "parallax"], steps=10)

The replay policies (REPLAY_POLICIES: stay, random, grid-oracle, grid-optimal, labels:<column>,
parallax, model) are built here from a version, its grids and a checkpoint; the walks and their
statistics are training/offline/walks.py and report.py. The trainer's model selection
(ReplaySelection) replays through the same code.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pyarrow as pa

from core.registry import Registry
from schemas.info import DatasetVersion
from schemas.samples import parse_key
from training.offline.report import replay_table, summarise
from training.offline.walks import (
    START_SETS,
    GridOptimal,
    GridOracle,
    Grids,
    RandomReplay,
    ReplayError,
    StayReplay,
    TablePolicy,
    agreement,
    detected_gain,
    label_moves,
    label_policy,
    load_grids,
    optimum,
    starts,
    walk,
)

DEFAULT_POLICIES = ("stay", "random", "grid-oracle", "grid-optimal", "labels:all", "parallax")  # and model with a checkpoint


def crop_moves(version: DatasetVersion, grids: Grids, decide_batch, size: tuple[int, int] | None = None,
               workers: int = 0, progress: bool = True, undetected: bool = False) -> dict:
    """{key: (dh, dv)} for every detected cell (and, with `undetected`, every cell with a stored crop), from
    `decide_batch(images (B, 3, H, W), depth mm (B, H, W))`."""
    from tqdm import tqdm

    from training.crops.reader import SIZE, crop_batches, shard_index

    shards = shard_index([str(p) for p in version.shard_files(grids.split)])
    keys = grids.keys[(grids.keys != "") if undetected else grids.detected].tolist()
    missing = [k for k in keys if k not in shards]
    if missing:
        raise ReplayError(f"{len(missing)} detected cells (first {missing[0]}) have no sample in {version.path / 'shards'}; "
                          "rebuild the version")
    out: dict[str, tuple[int, int]] = {}
    with tqdm(total=len(keys), desc="recorded crops", unit="crop", disable=not progress) as bar:
        for names, images, depths in crop_batches(shards, keys, size or SIZE, workers=workers):
            dh, dv = decide_batch(images, depths)
            out.update(zip(names, zip(np.asarray(dh).tolist(), np.asarray(dv).tolist())))
            bar.update(len(names))
    return out


def parallax_policy(version: DatasetVersion, grids: Grids, workers: int = 0, progress: bool = True) -> TablePolicy:
    from training.policies.parallax import ParallaxRule

    rule = ParallaxRule()
    moves = crop_moves(version, grids, lambda images, depths: rule.moves(depths.numpy()), workers=workers, progress=progress)
    return TablePolicy(*grids.table(moves))


def model_moves(version: DatasetVersion, grids: Grids, policy, workers: int = 0, progress: bool = True) -> dict:
    """{key: (dh, dv)} of a ModelPolicy (or anything with .moves(images) and .input_size) on every detected cell,
    and on the stored crops of undetected cells when it acts on lost faces."""
    return crop_moves(version, grids, lambda images, depths: policy.moves(images), policy.input_size, workers, progress,
                      undetected=getattr(policy, "acts_when_lost", False))


class TwoViewReplay:
    """A two-view ModelPolicy over the recorded grids: each step it reads the crop of the walk's cell and of
    the cell it came from (none at the first step, or where that cell has no crop) and the move between
    them. Decisions are cached per (cell, previous cell); crops are decoded once. Face lost, without
    a crop to act on: undo the last move, as the one-view table policy does."""

    def __init__(self, version: DatasetVersion, grids: Grids, policy, workers: int = 0):
        from training.crops.reader import shard_index

        self.policy, self.workers = policy, workers
        self.shards = shard_index([str(p) for p in version.shard_files(grids.split)])
        acts = getattr(policy, "acts_when_lost", False)
        self.readable = (grids.keys != "") & (True if acts else grids.detected)  # cells whose crop it acts on
        self.seen = (grids.keys != "") & grids.detected  # previous views it reads (live: the last detected crop)
        self.images: dict[str, object] = {}
        self.decided: dict[tuple[str, str], tuple[int, int]] = {}

    def _decode(self, keys: list[str]) -> None:
        import torch

        from training.crops.reader import crop_batches

        wanted = sorted(set(k for k in keys if k not in self.images))
        for names, images, _ in crop_batches(self.shards, wanted, self.policy.input_size, workers=self.workers):
            self.images.update(zip(names, torch.unbind(images)))

    def moves_at(self, grids, s, y, x, last, rng, step, steps):
        import torch

        from training.net.model import two_view_input

        py, px = y - last[:, 1], x - last[:, 0]
        here = self.readable[s, y, x]
        before = here & (step > 0) & self.seen[s, py, px]
        current = np.where(here, grids.keys[s, y, x], "")
        previous = np.where(before, grids.keys[s, py, px], "")
        pairs = [(c, p) for c, p in zip(current.tolist(), previous.tolist()) if c]
        todo = sorted(set(p for p in pairs if p not in self.decided))
        if todo:
            self._decode([k for pair in todo for k in pair if k])
            for first in range(0, len(todo), 256):
                chunk = todo[first:first + 256]
                now = torch.stack([self.images[c] for c, _ in chunk])
                then = torch.stack([self.images[p or c] for c, p in chunk])
                moves = torch.tensor([move_between(c, p) for c, p in chunk])
                has = torch.tensor([bool(p) for _, p in chunk])
                dh, dv = self.policy.moves(two_view_input(now, then, moves, has))
                self.decided.update(zip(chunk, zip(dh.tolist(), dv.tolist())))
        out = -last.copy()  # face lost (no crop to read): undo
        for i in np.flatnonzero(here):
            out[i] = self.decided[(current[i], previous[i])]
        return out



def move_between(key: str, previous: str) -> tuple[int, int]:
    """(dh, dv) from the cell of `previous` to that of `key`; (0, 0) without a previous view ("")."""
    if not previous:
        return 0, 0
    (_, gy, gx), (_, py, px) = parse_key(key), parse_key(previous)
    return gx - px, gy - py


def model_policy(version: DatasetVersion, grids: Grids, checkpoint: str, workers: int = 0, progress: bool = True):
    from training.net.checkpoint import load_checkpoint
    from training.policies.crop import ModelPolicy
    from training.policies.moves import none_threshold_of

    column = load_checkpoint(checkpoint)["label_column"]
    spec = version.info.label_spec(column)
    threshold = none_threshold_of(spec)
    policy = ModelPolicy(checkpoint, soft=threshold > 0, none_threshold=threshold, acts_when_lost=bool(spec.get("label_undetected")))
    if policy.views == 2:
        return TwoViewReplay(version, grids, policy, workers)
    return TablePolicy(*grids.table(model_moves(version, grids, policy, workers, progress)))


class ReplaySelection:
    """Replay on the recorded val grids, for model selection: the model's gain over `stay` from
    every detected interior start, and that gain as a fraction of its label column's."""

    def __init__(self, version, column: str, steps: int, workers: int):
        self.version, self.steps, self.workers = version, steps, workers
        self.grids = load_grids(version, "val")
        self.label_gain = detected_gain(self.grids, label_policy(version, self.grids, column), steps)
        self.acts_when_lost = bool(version.info.label_spec(column).get("label_undetected"))

    def __call__(self, model, device, input_size, none_threshold: float) -> dict:
        from training.policies.crop import ModelPolicy

        policy = ModelPolicy.wrap(model, input_size, none_threshold, device)
        policy.acts_when_lost = self.acts_when_lost
        if policy.views == 2:
            replayed = TwoViewReplay(self.version, self.grids, policy, self.workers)
        else:
            replayed = TablePolicy(*self.grids.table(model_moves(self.version, self.grids, policy, self.workers, progress=False)))
        gain = detected_gain(self.grids, replayed, self.steps)
        return {"replay_gain": gain, "replay_label_gain": self.label_gain,
                "replay_fraction": gain / self.label_gain if self.label_gain > 0 else 0.0}


@dataclass(frozen=True)
class ReplaySetup:
    """What a replay policy is built from: the version, its grids and the command's options."""

    version: DatasetVersion
    grids: Grids
    checkpoint: str | None = None
    workers: int = 0
    progress: bool = True


def _model(setup: ReplaySetup, _: str):
    if not setup.checkpoint:
        raise ReplayError("the 'model' policy needs --checkpoint (or leave it out of --policies)")
    return model_policy(setup.version, setup.grids, setup.checkpoint, setup.workers, setup.progress)


# name -> builder(setup, argument); `labels:<column>` passes the column as the argument
REPLAY_POLICIES: Registry[Callable[[ReplaySetup, str], object]] = Registry("replay policy", {
    "stay": lambda setup, _: StayReplay(),
    "random": lambda setup, _: RandomReplay(),
    "grid-oracle": lambda setup, _: GridOracle(),
    "grid-optimal": lambda setup, _: GridOptimal(),
    "labels": lambda setup, column: label_policy(setup.version, setup.grids, column),
    "parallax": lambda setup, _: parallax_policy(setup.version, setup.grids, setup.workers, setup.progress),
    "model": _model,
})
TAKES_ARGUMENT = ("labels",)


def build_policies(names: list[str], version: DatasetVersion, grids: Grids, checkpoint: str | None, workers: int = 0,
                   progress: bool = True) -> dict:
    label_columns = list(version.info.labels)
    expanded = []
    for name in names:
        expanded += [f"labels:{c}" for c in label_columns] if name == "labels:all" else [name]
    setup = ReplaySetup(version, grids, checkpoint, workers, progress)
    policies = {}
    for name in expanded:
        base, _, argument = name.partition(":")
        if base not in REPLAY_POLICIES or bool(argument) != (base in TAKES_ARGUMENT):
            choices = [f"{n}:<column>" if n in TAKES_ARGUMENT else n for n in REPLAY_POLICIES] + ["labels:all"]
            raise ReplayError(f"unknown replay policy {name!r}; choose from {', '.join(choices)} (label columns here: {label_columns})")
        policies[name] = REPLAY_POLICIES[base](setup, argument)
    if "stay" not in policies:
        policies = {"stay": StayReplay(), **policies}  # gains are measured against it
    if "grid-oracle" not in policies:
        policies = {**policies, "grid-oracle": GridOracle()}  # regrets are measured against it (and the optimum)
    return policies


def replay(version: DatasetVersion, names: list[str], steps: int = 10, checkpoint: str | None = None, split: str = "val",
           seed: int = 0, workers: int = 0, progress: bool = True,
           draw: Callable[[Grids, dict, np.ndarray], dict] | None = None) -> tuple[dict, pa.Table, dict]:
    """(summary, replay table, meta) of every policy from every start set; `draw(grids, walks, starts)` is shown the
    walks from the interior starts (the command draws a few scenes' media with it) and its answer is meta["media"]."""
    grids = load_grids(version, split)
    policies = build_policies(names, version, grids, checkpoint, workers, progress)
    start_cells = {which: starts(grids, which) for which in START_SETS}
    results = {which: {name: walk(grids, start, policy, steps, seed) for name, policy in policies.items()}
               for which, start in start_cells.items()}
    start_detected = {which: grids.detected[c[:, 0], c[:, 1], c[:, 2]] for which, c in start_cells.items()}
    optima = {which: optimum(grids, c, steps) for which, c in start_cells.items()}
    scenes = {which: grids.scene_ids[c[:, 0]] for which, c in start_cells.items()}
    meta = {"dataset": version.info.version, "data": str(version.path), "split": split, "scenes": int(len(grids.scene_ids)),
            "steps": steps, "seed": seed, "checkpoint": checkpoint, "border": grids.border}
    columns = {c: label_moves(version, grids, c) for c in version.info.labels}
    meta["agreement"] = {name: {c: agreement(p, grids, moves) for c, moves in columns.items()}
                         for name, p in policies.items() if name in ("parallax", "model") and isinstance(p, TablePolicy)}
    if draw is not None:
        meta["media"] = draw(grids, results["interior"], start_cells["interior"])
    return summarise(results, start_detected, optima, scenes, seed), replay_table(results, grids, start_cells), meta


def media_column(version: DatasetVersion, wanted: str | None, trained: str | None) -> str | None:
    """The label column the landscape draws: `wanted` (checked), else the checkpoint's, else plan, else the first."""
    columns = list(version.info.labels)
    if wanted is not None and wanted not in columns:
        raise ReplayError(f"--media-labels {wanted!r}: {version.path} has no such label column (it has {columns or 'none'}); "
                          f"make it with `make labels METHOD={wanted} DATA={version.path}`")
    for column in (wanted, trained, "plan"):
        if column in columns:
            return column
    return columns[0] if columns else None
