"""Training data: stream a version's WebDataset shards, join labels by key, decode, augment, batch.

    from training.data import DataSpec, label_index, batches
    index = label_index(version, "ec")                                  # key -> (h, v) targets
    spec = DataSpec(version, index, split="train", batch_size=32, seed=0)
    for batch in batches(spec, epoch=0):                                 # dict of tensors
        ...

Every stage is a small generator. The order of an epoch depends only on (seed, epoch),
and each sample's augmentation on (seed, epoch, position), so `skip` can resume an
epoch exactly where it stopped.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
import pyarrow as pa
import torch
import webdataset as wds
from PIL import Image
from torchvision import tv_tensors
from torchvision.transforms import v2

from labelers.store import read_labels
from schemas.info import DatasetVersion
from schemas.tables import SCENES, SCORES, label_vectors, read_table

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
DEPTH_MAX_M = 4.0  # depth target = clip(depth_m / 4 m, 0, 1): the face sits near 0.5, background at 1
SIZE = (160, 128)  # H x W, as the crops are written
SHUFFLE_BUFFER = 1000


class DataError(ValueError):
    """Training data is missing or broken (the message names the file and the fix)."""


@dataclass(frozen=True)
class LabelIndex:
    column: str
    targets: dict[str, tuple[np.ndarray, np.ndarray]]  # key -> (h, v) probabilities
    split_of: dict[str, str]  # key -> split
    score_of: dict[str, float]  # key -> score, for the --max-score filter

    def keys(self, split: str, max_score: float | None = None) -> list[str]:
        return [k for k, s in self.split_of.items() if s == split and (max_score is None or self.score_of[k] <= max_score)]


def label_index(version: DatasetVersion, column: str) -> LabelIndex:
    table, lineage = read_labels(version)
    if table is None:
        raise DataError(f"{version.path}: no labels.parquet; make them with `make labels METHOD={column} DATA={version.path}`")
    available = [n for n in table.column_names if n not in ("scene_id", "gx", "gy", "key")]
    if column not in available:
        raise DataError(f"label column {column!r} is not in {version.path / 'labels.parquet'}; available: {available} "
                        f"(add it with `make labels METHOD={column}` or SPEC=<file>)")
    h, valid = label_vectors(table.column(column), "h")
    v, _ = label_vectors(table.column(column), "v")
    keys = table.column("key").to_pylist()
    scenes = read_table(version.file("scenes.parquet"), SCENES)
    scene_split = dict(zip(scenes.column("scene_id").to_pylist(), scenes.column("split").to_pylist()))
    scores = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files()])
    score_of = {k: s for k, s in zip(scores.column("key").to_pylist(), scores.column("score").to_pylist()) if k}
    targets, split_of = {}, {}
    for i, key in enumerate(keys):
        if valid[i]:
            targets[key] = (h[i].astype(np.float32), v[i].astype(np.float32))
            split_of[key] = scene_split[int(table.column("scene_id")[i].as_py())]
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
    shards: tuple[str, ...] = field(default=())

    def shard_urls(self) -> list[str]:
        urls = self.shards or tuple(str(p) for p in self.version.shard_files(self.split))
        if not urls:
            raise DataError(f"{self.version.path}: no shards for split {self.split!r}; rebuild the version (make dataset)")
        return list(urls)

    def size(self) -> int:
        return len(self.index.keys(self.split, self.max_score))


def _raw_samples(urls: list[str]) -> Iterator[dict]:
    def reraise(exn: Exception) -> bool:
        where = next((a for a in exn.args if isinstance(a, str) and a.endswith(".tar")), "a shard")
        raise DataError(f"{where}: corrupt shard ({exn}); rebuild the version or delete and re-sweep it") from exn

    try:
        for sample in wds.WebDataset(urls, shardshuffle=False, handler=reraise, empty_check=False):
            yield sample
    except DataError:
        raise
    except Exception as exn:  # errors raised outside the handler (e.g. while opening)
        raise DataError(f"{urls}: unreadable shard ({exn})") from exn


def _joined(samples: Iterator[dict], spec: DataSpec) -> Iterator[dict]:
    wanted = set(spec.index.keys(spec.split, spec.max_score))
    seen: set[str] = set()
    for sample in samples:
        if sample["__key__"] in seen:  # would be trained on twice
            raise DataError(f"{sample.get('__url__', 'a shard')}: sample {sample['__key__']} appears twice in the shards; "
                            "the version is corrupt, `make verify` lists the problems")
        seen.add(sample["__key__"])
        if sample["__key__"] in wanted:
            missing = {"face.jpg", "depth.png"} - set(sample)
            if missing:
                raise DataError(f"{sample.get('__url__', 'a shard')}: sample {sample['__key__']} lacks {sorted(missing)}")
            yield sample


def _shuffled(samples: Iterator[dict], rng: np.random.Generator, size: int) -> Iterator[dict]:
    buffer: list[dict] = []
    for sample in samples:
        buffer.append(sample)
        if len(buffer) >= size:
            yield buffer.pop(int(rng.integers(len(buffer))))
    while buffer:
        yield buffer.pop(int(rng.integers(len(buffer))))


AUGMENT = v2.Compose([
    v2.ColorJitter(brightness=0.3, contrast=0.3, saturation=0.3, hue=0.05),
    v2.RandomApply([v2.GaussianBlur(kernel_size=5, sigma=(0.1, 1.5))], p=0.3),
    v2.RandomPerspective(distortion_scale=0.15, p=0.3),  # geometric: moves the depth target identically
])
NORMALISE = v2.Normalize(IMAGENET_MEAN, IMAGENET_STD)


def decode_crops(face_jpg: bytes, depth_png: bytes, sample_seed: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """(normalised image (3, H, W), depth target (1, H, W) in [0, 1]) from the stored crop bytes.

    The closed-loop evaluator feeds live crops through this same function."""
    face = Image.open(io.BytesIO(face_jpg)).convert("RGB")
    depth_mm = np.asarray(Image.open(io.BytesIO(depth_png)), dtype=np.float32)
    image = tv_tensors.Image(torch.from_numpy(np.asarray(face).copy()).permute(2, 0, 1))
    depth = tv_tensors.Mask(torch.from_numpy(np.clip(depth_mm / 1000.0 / DEPTH_MAX_M, 0.0, 1.0))[None])
    if image.shape[-2:] != SIZE:
        image, depth = v2.Resize(SIZE, antialias=True)(image), v2.Resize(SIZE, interpolation=v2.InterpolationMode.NEAREST)(depth)
    if sample_seed is not None:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(sample_seed)
            image, depth = AUGMENT(image, depth)
    return NORMALISE(image.float() / 255.0), depth.as_subclass(torch.Tensor).float()


def decode(sample: dict, spec: DataSpec, sample_seed: int | None) -> dict:
    try:
        image, depth = decode_crops(sample["face.jpg"], sample["depth.png"], sample_seed)
    except Exception as exc:
        raise DataError(f"{sample.get('__url__', 'a shard')}: sample {sample['__key__']} does not decode ({exc})") from exc
    h, v = spec.index.targets[sample["__key__"]]
    return {"image": image, "depth": depth, "h": torch.from_numpy(h), "v": torch.from_numpy(v), "key": sample["__key__"]}


def samples(spec: DataSpec, epoch: int, skip: int = 0) -> Iterator[dict]:
    """Decoded samples of one epoch, the first `skip` left out (exact resume)."""
    rng = np.random.default_rng([spec.seed, epoch])
    urls = spec.shard_urls()
    if spec.shuffle:
        urls = [urls[i] for i in rng.permutation(len(urls))]
    stream = _joined(_raw_samples(urls), spec)
    if spec.shuffle:
        stream = _shuffled(stream, rng, SHUFFLE_BUFFER)
    for position, sample in enumerate(stream):
        if position < skip:
            continue
        seed = int(np.random.SeedSequence([spec.seed, epoch, position]).generate_state(1)[0]) if spec.augment else None
        yield decode(sample, spec, seed)


def batches(spec: DataSpec, epoch: int, skip_batches: int = 0) -> Iterator[dict]:
    batch: list[dict] = []
    for sample in samples(spec, epoch, skip=skip_batches * spec.batch_size):
        batch.append(sample)
        if len(batch) == spec.batch_size:
            yield collate(batch)
            batch = []
    if batch:
        yield collate(batch)


def collate(items: list[dict]) -> dict:
    out = {k: torch.stack([item[k] for item in items]) for k in ("image", "depth", "h", "v")}
    out["key"] = [item["key"] for item in items]
    return out

