"""Training data: a version's labelled samples, joined by key with their crops (training/crops), in epochs of batches.

    from training.fit.data import DataSpec, label_index, batches
    index = label_index(version, "ec")                                   # key -> (h, v) targets
    spec = DataSpec(version, index, split="train", batch_size=32, seed=0, input_size=(80, 64))
    for batch in batches(spec, epoch=0, workers=2):                       # dict of tensors
        ...

The shards are indexed once (where each sample's face.jpg and depth.png bytes lie), so
samples are read by key in any order. An epoch's order is a permutation drawn from
(seed, epoch), its batches are fixed chunks of it, and each sample's augmentation
depends only on (seed, epoch, position). So `skip_batches` resumes an epoch exactly,
and decoding in DataLoader worker processes gives the same batches as one process.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
import pyarrow as pa
import torch

from core.seeds import PREVIOUS_VIEW, PREVIOUS_VIEW_PLAIN
from labelers.store import read_labels
from schemas.info import LABELS_FILE, DatasetVersion
from schemas.samples import CROPS, parse_key, sample_key
from schemas.tables import LABEL_KEYS, SCORES, label_vectors, read_table, scene_splits
from training.crops.reader import SIZE, DataError, ShardIndex, augment, finish, load_crops, normalise, shard_index, stream
from training.net.model import two_view_input


@dataclass(frozen=True)
class LabelIndex:
    column: str
    targets: dict[str, tuple[np.ndarray, np.ndarray]]  # key -> (h, v) probabilities
    split_of: dict[str, str]  # key -> split
    score_of: dict[str, float]  # key -> score, for the --max-score filter

    def keys(self, split: str, max_score: float | None = None) -> list[str]:
        return [k for k, s in self.split_of.items() if s == split and (max_score is None or (self.score_of.get(k) or 0.0) <= max_score)]


def label_index(version: DatasetVersion, column: str) -> LabelIndex:
    table, lineage = read_labels(version)
    if table is None:
        raise DataError(f"{version.path}: no labels.parquet; make them with `make labels METHOD={column} DATA={version.path}`")
    available = [n for n in table.column_names if n not in LABEL_KEYS]
    if column not in available:
        raise DataError(f"label column {column!r} is not in {version.path / LABELS_FILE}; available: {available} "
                        f"(add it with `make labels METHOD={column}` or SPEC=<file>)")
    h, valid = label_vectors(table.column(column), "h")
    v, _ = label_vectors(table.column(column), "v")
    keys = table.column("key").to_pylist()
    scene_split = scene_splits(version)
    scores = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files()])
    score_of = {k: s for k, s in zip(scores.column("key").to_pylist(), scores.column("score").to_pylist()) if k}
    targets, split_of = {}, {}
    scene_ids = table.column("scene_id").to_pylist()
    for i, key in enumerate(keys):
        if valid[i]:
            targets[key] = (h[i].astype(np.float32), v[i].astype(np.float32))
            split_of[key] = scene_split[scene_ids[i]]
    if not targets:
        raise DataError(f"label column {column!r} of {version.path} labels no cell; the grid may be smaller than twice its border")
    return LabelIndex(column, targets, split_of, score_of)








@dataclass(frozen=True)
class DataSpec:
    version: DatasetVersion
    index: LabelIndex
    split: str
    batch_size: int
    seed: int = 0
    augment: bool = False
    shuffle: bool = False
    max_score: float | None = None
    input_size: tuple[int, int] = SIZE  # network input H x W
    shards: tuple[str, ...] = field(default=())
    views: int = 1  # 2: each sample also carries a previous view (`previous_cell`)

    def shard_urls(self) -> list[str]:
        urls = self.shards or tuple(str(p) for p in self.version.shard_files(self.split))
        if not urls:
            raise DataError(f"{self.version.path}: no shards for split {self.split!r}; rebuild the version (make dataset)")
        return list(urls)

    def size(self) -> int:
        return len(self.index.keys(self.split, self.max_score))


# ---- decoding and augmentation, per sample with OpenCV (uint8 / uint16 throughout)



















NO_PREVIOUS_P = 0.1  # two views: the share of samples shown without a previous view (an episode's first step)
NEIGHBOURS = [(dh, dv) for dv in (-1, 0, 1) for dh in (-1, 0, 1)]


def previous_cell(key: str, shards: ShardIndex, rng: np.random.Generator) -> tuple[str | None, tuple[int, int]]:
    """(previous key or None, move from it to `key`): a random recorded neighbour of the cell (itself included,
    as after a stay), or none with probability NO_PREVIOUS_P; the move is (0, 0) without one."""
    if rng.random() < NO_PREVIOUS_P:
        return None, (0, 0)
    scene, gy, gx = parse_key(key)
    candidates = [(dh, dv) for dh, dv in NEIGHBOURS if gy - dv >= 0 and gx - dh >= 0 and sample_key(scene, gy - dv, gx - dh) in shards]
    dh, dv = candidates[int(rng.integers(len(candidates)))]  # the cell itself is always a candidate
    return sample_key(scene, gy - dv, gx - dh), (dh, dv)


def _view_rng(spec: DataSpec, key: str, seed: int | None) -> np.random.Generator:
    """The previous-view draw of a sample: from its augmentation seed, or (no augmentation) from the key."""
    return np.random.default_rng([seed, PREVIOUS_VIEW] if seed is not None else [spec.seed, PREVIOUS_VIEW_PLAIN, *parse_key(key)])


class SampleSet(torch.utils.data.Dataset):
    """Map-style view of a split: item (key, sample seed or None) -> decoded sample."""

    def __init__(self, spec: DataSpec, shards: ShardIndex):
        self.spec, self.shards = spec, shards

    def __len__(self) -> int:
        return self.spec.size()

    def _crops(self, key: str, seed: int | None) -> tuple[np.ndarray, np.ndarray]:
        face, depth = self.shards.read(key)
        try:
            image, depth_mm = load_crops(face, depth, self.spec.input_size)
            if seed is not None:
                image, depth_mm = augment(image, depth_mm, seed)
        except Exception as exc:
            raise DataError(f"{self.shards.url_of(key)}: sample {key} does not decode ({exc})") from exc
        return image, depth_mm

    def __getitem__(self, item: tuple[str, int | None]) -> dict:
        key, seed = item
        image, depth_mm = self._crops(key, seed)
        h, v = self.spec.index.targets[key]
        out = {"image": torch.from_numpy(image), "depth": torch.from_numpy(depth_mm.astype(np.int16)),
               "h": torch.from_numpy(h), "v": torch.from_numpy(v), "key": key}
        if self.spec.views == 2:  # the previous view augmented like this one: no spurious colour change between them
            previous, move = previous_cell(key, self.shards, _view_rng(self.spec, key, seed))
            out["previous"] = torch.from_numpy(self._crops(previous, seed)[0]) if previous else out["image"]
            out["last_move"] = torch.tensor(move, dtype=torch.int8)
            out["has_previous"] = torch.tensor(previous is not None)
        return out








def split_shards(spec: DataSpec) -> ShardIndex:
    """The split's shard index, checked to hold every labelled key."""
    shards = shard_index(spec.shard_urls())
    wanted = spec.index.keys(spec.split, spec.max_score)
    missing = [k for k in wanted if k not in shards]
    if missing:
        raise DataError(f"{len(missing)} labelled {spec.split} samples (first {missing[0]}) are in no shard of "
                        f"{spec.version.path / 'shards'}; the labels belong to another version or the shards are damaged")
    for key in wanted:
        lacking = [m for m in CROPS if m not in shards.where[key][1]]
        if lacking:
            raise DataError(f"{shards.url_of(key)}: sample {key} lacks {lacking}; the shard is damaged: rebuild the version")
        broken = shards.damaged(key)
        if broken:
            raise DataError(f"{shards.url_of(key)}: sample {key}: {broken} does not decode (not a whole JPEG / PNG); "
                            "the shard is damaged: rebuild the version")
    return shards


def epoch_items(spec: DataSpec, epoch: int, shards: ShardIndex | None = None) -> list[tuple[str, int | None]]:
    """(key, augmentation seed) of every sample of an epoch, in order (`shards`: the split's checked index)."""
    shards = shards or split_shards(spec)
    order = spec.index.keys(spec.split, spec.max_score)
    position = {k: i for i, k in enumerate(shards.keys())}
    order.sort(key=position.__getitem__)  # shard order: independent of the label table's row order
    if spec.shuffle:
        rng = np.random.default_rng([spec.seed, epoch])
        order = [order[i] for i in rng.permutation(len(order))]
    if not spec.augment:
        return [(key, None) for key in order]
    seeds = np.random.SeedSequence([spec.seed, epoch]).generate_state(len(order), np.uint64) if order else []
    return [(key, int(s)) for key, s in zip(order, seeds)]






def batches(spec: DataSpec, epoch: int, skip_batches: int = 0, workers: int = 0) -> Iterator[dict]:
    """The epoch's batches from `skip_batches` on; `workers` > 0 decodes and augments in that many
    processes (same batches as 0 workers, in the same order)."""
    shards = split_shards(spec)  # index and integrity check once per epoch
    items = epoch_items(spec, epoch, shards)
    chunks = [items[i:i + spec.batch_size] for i in range(skip_batches * spec.batch_size, len(items), spec.batch_size)]
    for batch in stream(SampleSet(spec, shards), chunks, collate, workers):
        batch["image"], batch["depth"] = finish(batch["image"], batch["depth"])
        if spec.views == 2:
            batch["image"] = two_view_input(batch["image"], normalise(batch.pop("previous")), batch.pop("last_move"), batch.pop("has_previous"))
        yield batch


def collate(items: list[dict]) -> dict:
    """Stack decoded samples; still integers (4x less to pass between processes than floats)."""
    out = {k: torch.stack([item[k] for item in items]) for k in ("image", "depth", "h", "v", "previous", "last_move", "has_previous")
           if k in items[0]}
    out["key"] = [item["key"] for item in items]
    return out
