"""Recorded and live crops as the networks read them: the shard index, decode, resize, augment, batch.

    from training.crops.reader import shard_index, load_crops, decode_crops, crop_batches
    shards = shard_index(urls)                       # where each sample's face.jpg and depth.png bytes lie
    rgb, depth_mm = load_crops(*shards.read(key))    # uint8 RGB and uint16 mm at the thesis input size
    image, depth = decode_crops(face, depth, sample_seed=7)   # normalised tensors, augmented from the seed

One reader for every user of crops: the trainer (training/fit/data.py), replay (training/offline),
the crop policies (training/policies/crop.py), the trial cache and the live trial policy.
Every resize goes through `fit_crops`, every augmentation through `augment` (uint8 / uint16 throughout).
"""

from __future__ import annotations

import os
from typing import Iterator

import cv2
import numpy as np
import torch

from core.errors import UserError
from schemas.samples import CROPS, SIGNATURES, ShardError, decode_depth, decode_face, scan_shard
from training.net.backbones import INPUT_SIZE as SIZE  # H x W, as the crops are written (the thesis input size)

IMAGENET_MEAN = (0.485, 0.456, 0.406)

IMAGENET_STD = (0.229, 0.224, 0.225)

DEPTH_MAX_M = 4.0  # depth target = clip(depth_m / 4 m, 0, 1): the face sits near 0.5, background at 1

DEPTH_MAX_MM = int(DEPTH_MAX_M * 1000)

cv2.setNumThreads(1)  # per-sample work is tiny; and OpenCV's thread pool deadlocks in forked DataLoader workers

class DataError(UserError, ValueError):
    """Training data is missing or broken (the message names the file and the fix)."""

class ShardIndex:
    """Where each sample's members lie in a set of tar shards; reads them by key.

    Building it reads only the tar headers. A shard whose headers break off, whose data
    runs past its end, or that holds a key twice is refused, naming the shard."""

    def __init__(self, urls: list[str] | tuple[str, ...]):
        self.urls = tuple(str(u) for u in urls)
        self.where: dict[str, tuple[int, dict[str, tuple[int, int]]]] = {}
        for number, url in enumerate(self.urls):
            for key, members in scan_shard(url).items():
                if key in self.where:
                    raise ShardError(f"{url}: sample {key} appears twice in the shards; the version is corrupt, "
                                    "`make verify` lists the problems")
                self.where[key] = (number, members)
        self._files: dict[int, int] = {}
        self._pid = os.getpid()

    def __contains__(self, key: str) -> bool:
        return key in self.where

    def keys(self) -> list[str]:
        return list(self.where)

    def url_of(self, key: str) -> str:
        return self.urls[self.where[key][0]]

    def _fd(self, number: int) -> int:
        if os.getpid() != self._pid:  # a forked worker opens its own files
            self._files, self._pid = {}, os.getpid()
        if number not in self._files:
            self._files[number] = os.open(self.urls[number], os.O_RDONLY)
        return self._files[number]

    def read(self, key: str, members: tuple[str, ...] = CROPS) -> tuple[bytes, ...]:
        number, where = self.where[key]
        missing = [m for m in members if m not in where]
        if missing:
            raise DataError(f"{self.urls[number]}: sample {key} lacks {missing}")
        return tuple(os.pread(self._fd(number), where[m][1], where[m][0]) for m in members)

    def damaged(self, key: str) -> str | None:
        """The first crop member of `key` whose bytes do not start and end as a whole JPEG / PNG does
        (a cheap check of a few bytes, before training starts), or None."""
        number, where = self.where[key]
        for member in CROPS:
            head, tail = SIGNATURES[member]
            offset, size = where[member]
            if size < len(head) + len(tail) or os.pread(self._fd(number), len(head), offset) != head \
                    or os.pread(self._fd(number), len(tail), offset + size - len(tail)) != tail:
                return member
        return None

_INDEXES: dict[tuple, ShardIndex] = {}

def shard_index(urls: list[str]) -> ShardIndex:
    """A ShardIndex, built once per process for the same files (same sizes and times)."""
    stamp = tuple((u, os.stat(u).st_size, os.stat(u).st_mtime_ns) for u in urls)
    if stamp not in _INDEXES:
        _INDEXES[stamp] = ShardIndex(urls)
    return _INDEXES[stamp]

NORMALISE_MEAN = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)

NORMALISE_STD = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)

LUMA = np.array([0.299, 0.587, 0.114])

TO_YIQ = np.array([[0.299, 0.587, 0.114], [0.596, -0.274, -0.322], [0.211, -0.523, 0.312]])

JITTER = 0.3  # brightness, contrast and saturation factors drawn from [1 - JITTER, 1 + JITTER]

HUE = 0.05  # hue rotation drawn from [-HUE, HUE] turns

BLUR_P, BLUR_SIGMA, BLUR_TAPS = 0.3, (0.1, 1.5), 5

PERSPECTIVE_P, PERSPECTIVE_DISTORTION = 0.3, 0.15

def load_crops(face_jpg: bytes, depth_png: bytes, size: tuple[int, int] = SIZE) -> tuple[np.ndarray, np.ndarray]:
    """(RGB image (H, W, 3) uint8, depth (H, W) uint16 millimetres clipped to DEPTH_MAX_M) at `size` (H, W)."""
    return fit_crops(decode_face(face_jpg), decode_depth(depth_png), size)

def fit_crops(rgb: np.ndarray, depth: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Decoded crops (RGB uint8, depth uint16 mm) at `size` (H, W): area-averaged colour, nearest-neighbour depth
    clipped to DEPTH_MAX_M. Every reader of crops (training, replay, live, the trial cache) resizes here."""
    height, width = size
    if rgb.shape[:2] != size:
        rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
    if depth.shape != size:  # nearest neighbour: no mixed depths at occluder edges
        depth = depth[np.arange(height) * depth.shape[0] // height][:, np.arange(width) * depth.shape[1] // width]
    return rgb, np.minimum(depth, DEPTH_MAX_MM)

def homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(3, 3) H with H @ [x, y, 1] ~ dst for the 4 point pairs (x, y) in src."""
    return cv2.getPerspectiveTransform(np.float32(src), np.float32(dst)).astype(np.float64)

def colour_transform(brightness: float, contrast: float, saturation: float, hue: float, mean_grey: float) -> np.ndarray:
    """Brightness, contrast (about the brightened mean grey), saturation and hue (YIQ rotation by `hue`
    turns) as one affine map of RGB values: (3, 4) for cv2.transform."""
    saturate = (1 - saturation) * np.outer(np.ones(3), LUMA) + saturation * np.eye(3)
    c, s = np.cos(2 * np.pi * hue), np.sin(2 * np.pi * hue)
    turn = np.linalg.inv(TO_YIQ) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ TO_YIQ @ saturate
    offset = turn @ np.full(3, (1 - contrast) * brightness * mean_grey)
    return np.hstack([turn * contrast * brightness, offset[:, None]])

def augment(image: np.ndarray, depth: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Colour jitter, blur (p 0.3) and a random perspective (p 0.3) that moves image and depth alike.

    image (H, W, 3) uint8 RGB, depth (H, W) uint16 mm; every draw comes from `seed`."""
    rng = np.random.default_rng(seed)
    height, width = depth.shape
    brightness, contrast, saturation = rng.uniform(1 - JITTER, 1 + JITTER, 3)
    hue = rng.uniform(-HUE, HUE)
    mean_grey = float(cv2.mean(image)[:3] @ LUMA)
    image = cv2.transform(image, colour_transform(brightness, contrast, saturation, hue, mean_grey))  # rounds, saturates
    if rng.random() < BLUR_P:
        sigma = rng.uniform(*BLUR_SIGMA)
        image = cv2.GaussianBlur(image, (BLUR_TAPS, BLUR_TAPS), sigma, borderType=cv2.BORDER_REFLECT_101)
    if rng.random() < PERSPECTIVE_P:
        corners = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]], dtype=np.float64)
        inward = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]])
        moved = corners + inward * rng.uniform(0, 1, (4, 2)) * [PERSPECTIVE_DISTORTION * width / 2, PERSPECTIVE_DISTORTION * height / 2]
        matrix = homography(corners, moved)  # the picture's corners land on `moved`: one matrix for both
        image = cv2.warpPerspective(image, matrix, (width, height), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))
        depth = cv2.warpPerspective(depth, matrix, (width, height), flags=cv2.INTER_NEAREST, borderValue=DEPTH_MAX_MM)
    return image, depth

def finish(images: torch.Tensor, depths: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Network input from stacked integers: (B, H, W, 3) uint8 -> (B, 3, H, W) ImageNet-normalised float;
    (B, H, W) uint16 mm -> (B, 1, H, W) depth target in [0, 1]."""
    return normalise(images), depths.to(torch.float32).mul_(1 / DEPTH_MAX_MM)[:, None]

def normalise(images: torch.Tensor) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) ImageNet-normalised float."""
    return images.permute(0, 3, 1, 2).float().mul_(1 / 255.0).sub_(NORMALISE_MEAN).div_(NORMALISE_STD).contiguous()

def decode_crops(face_jpg: bytes, depth_png: bytes, sample_seed: int | None = None,
                 size: tuple[int, int] = SIZE) -> tuple[torch.Tensor, torch.Tensor]:
    """(normalised image (3, H, W), depth target (1, H, W)) of one sample, as training sees it.

    The closed-loop evaluator and replay feed live or recorded crops through this same function."""
    image, depth = load_crops(face_jpg, depth_png, size)
    if sample_seed is not None:
        image, depth = augment(image, depth, sample_seed)
    images, depths = finish(torch.from_numpy(image)[None], torch.from_numpy(depth.astype(np.int16))[None])
    return images[0], depths[0]

class CropSet(torch.utils.data.Dataset):
    """Map-style: key -> (key, uint8 image, int16 depth mm) at `size`, no labels, no augmentation."""

    def __init__(self, shards: ShardIndex, size: tuple[int, int]):
        self.shards, self.size = shards, size

    def __getitem__(self, key: str) -> tuple[str, torch.Tensor, torch.Tensor]:
        face, depth = self.shards.read(key)
        try:
            image, depth_mm = load_crops(face, depth, self.size)
        except Exception as exc:
            raise DataError(f"{self.shards.url_of(key)}: sample {key} does not decode ({exc})") from exc
        return key, torch.from_numpy(image), torch.from_numpy(depth_mm.astype(np.int16))

def _stack_crops(items: list) -> tuple[list[str], torch.Tensor, torch.Tensor]:
    return [i[0] for i in items], torch.stack([i[1] for i in items]), torch.stack([i[2] for i in items])

def crop_batches(shards: ShardIndex, keys: list[str], size: tuple[int, int] = SIZE, batch_size: int = 256,
                 workers: int = 0) -> Iterator[tuple[list[str], torch.Tensor, torch.Tensor]]:
    """(keys, normalised images (B, 3, H, W), depth mm (B, H, W) int16) of recorded crops, in key order."""
    chunks = [keys[i:i + batch_size] for i in range(0, len(keys), batch_size)]
    for names, images, depths in stream(CropSet(shards, size), chunks, _stack_crops, workers):
        yield names, finish(images, depths)[0], depths

def _worker_init(_: int) -> None:
    torch.set_num_threads(1)

def stream(dataset, chunks: list[list], collate_fn, workers: int) -> Iterator:
    """collate_fn of each chunk's items, in chunk order: in this process, or decoded by `workers` forked processes."""
    if workers == 0 or not chunks:
        return (collate_fn([dataset[item] for item in chunk]) for chunk in chunks)
    return iter(torch.utils.data.DataLoader(dataset, batch_sampler=chunks, num_workers=workers, collate_fn=collate_fn,
                                            worker_init_fn=_worker_init, prefetch_factor=4, multiprocessing_context="fork"))
