"""Decoded, resized crops of a version, cached once on disk as uint8 arrays and memory-mapped.

    from training.trial.cache import crop_cache
    cache = crop_cache(version, "train", size=(48, 40))   # built on first use (progress bar), then opened in ~1 s
    cache.rgb[i], cache.depth[i]                           # (H, W, 3) / (H, W) uint8 of sample cache.keys[i]
    cache.parallax[i]                                      # (dh, dv) of the depth rule on the full-size depth crop
    cache.features[i]                                      # the face pipeline's outputs at the cell (CELL_FEATURES order)

Every cell with a stored sample is cached (detected or not). Colour and depth are resized by the
same function the live policy uses (training.crops.reader.fit_crops); depth is kept as
round(mm / DEPTH_MAX_MM * 255). The folder is the machine cache's (the one of generated humans and
galleries) `crops/<version id>/<split>-<H>x<W>`, written to a temporary folder and renamed, so
an interrupted build leaves nothing half-made. A cache whose shards changed since is rebuilt.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from core.files import json_text
from schemas.info import DatasetVersion
from schemas.inputs import CELL_FEATURES
from schemas.samples import parse_key
from schemas.tables import SCORES, read_table

CACHE_FORMAT = 1
FEATURES = tuple(CELL_FEATURES)
CHUNK = 512  # samples decoded per task


@dataclass(frozen=True)
class CropCache:
    folder: Path
    keys: np.ndarray  # (N,) object
    cells: np.ndarray  # (N, 3) int64 scene_id, gy, gx
    rgb: np.ndarray  # (N, H, W, 3) uint8, memory-mapped
    depth: np.ndarray  # (N, H, W) uint8, memory-mapped
    parallax: np.ndarray  # (N, 2) int8
    features: np.ndarray  # (N, len(FEATURES)) float32

    def __len__(self) -> int:
        return len(self.keys)


def depth_to_u8(depth_mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres (clipped to DEPTH_MAX_MM) -> uint8 in steps of DEPTH_MAX_MM / 255 (~16 mm)."""
    from training.crops.reader import DEPTH_MAX_MM

    return np.rint(np.minimum(depth_mm, DEPTH_MAX_MM).astype(np.float32) * (255.0 / DEPTH_MAX_MM)).astype(np.uint8)


def _scale(name: str, width: int, height: int) -> float:
    return width if name in ("box_x0", "box_x1") else height if name in ("box_y0", "box_y1") else 1


def cell_features(table: pa.Table, width: int, height: int) -> np.ndarray:
    """(rows, len(FEATURES)) float32 of a scores table: missing values 0, box corners as fractions of the frame."""
    out = np.zeros((table.num_rows, len(FEATURES)), np.float32)
    for i, name in enumerate(FEATURES):
        values = np.array([np.nan if v is None else v for v in table.column(name).to_pylist()], np.float64)
        out[:, i] = np.nan_to_num(values) / _scale(name, width, height)
    return out


def feature_vector(detected: bool, outputs: dict, width: int, height: int) -> np.ndarray:
    """(len(FEATURES),) float32 of one live view, as cell_features makes it from the table: `outputs` is
    pipelines.face.cells.CellView.pipeline_outputs() (empty without a match), rounded through float32 as stored."""
    values = {"detected": float(detected), **outputs}
    return np.array([np.float32(values.get(name) or 0.0) / _scale(name, width, height) for name in FEATURES], np.float32)


def cache_folder(version: DatasetVersion, split: str, size: tuple[int, int]) -> Path:
    from pipelines.config import config_from_dict

    return _folder(config_from_dict(version.info.config), version, split, size)


def _folder(config, version: DatasetVersion, split: str, size: tuple[int, int]) -> Path:
    from pipelines.resolved import machine_cache_dir

    return machine_cache_dir(config) / "crops" / version.info.version / f"{split}-{size[0]}x{size[1]}"


def _stamp(version: DatasetVersion, split: str) -> list:
    files = [Path(p) for p in version.shard_files(split)] + [Path(p) for p in version.scores_files(split)]
    return [[f.name, f.stat().st_size, f.stat().st_mtime_ns] for f in files]


class _Decode:
    """key chunk -> (rgb, depth, parallax) arrays; a picklable task for DataLoader workers."""

    def __init__(self, urls: list[str], size: tuple[int, int]):
        self.urls, self.size = urls, size

    def __getitem__(self, keys: list[str]):
        from schemas.samples import decode_depth, decode_face
        from training.crops.reader import SIZE, DataError, fit_crops, shard_index
        from training.policies.parallax import ParallaxRule

        shards, rule = shard_index(self.urls), ParallaxRule()
        rgb = np.empty((len(keys),) + self.size + (3,), np.uint8)
        depth = np.empty((len(keys),) + self.size, np.uint8)
        full = np.empty((len(keys),) + SIZE, np.uint16)
        for i, key in enumerate(keys):
            face_jpg, depth_png = shards.read(key)
            try:
                colour, depth_mm = decode_face(face_jpg), decode_depth(depth_png)
            except ValueError as exc:
                raise DataError(f"{shards.url_of(key)}: sample {key} does not decode ({exc}); rebuild the version") from exc
            small_rgb, small_depth = fit_crops(colour, depth_mm, self.size)
            rgb[i], depth[i] = small_rgb, depth_to_u8(small_depth)
            full[i] = fit_crops(colour, depth_mm, SIZE)[1]
        dh, dv = rule.moves(full)
        return rgb, depth, np.stack([dh, dv], 1).astype(np.int8)


def _allocated_memmap(path: Path, shape: tuple[int, ...]) -> np.memmap:
    """A uint8 .npy memory map whose blocks are reserved now: a full disk raises ENOSPC here, naming the
    file, instead of killing the process with SIGBUS at the first write into a sparse page."""
    array = np.lib.format.open_memmap(path, "w+", np.uint8, shape)
    with open(path, "r+b") as handle:
        try:
            os.posix_fallocate(handle.fileno(), 0, os.fstat(handle.fileno()).st_size)
        except OSError as exc:
            if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                return array  # a file system without reservation: stay sparse
            raise OSError(exc.errno, f"{exc.strerror} (the crop cache needs {array.nbytes / 2**20:.0f} MiB)", str(path)) from None
    return array


def _build(version: DatasetVersion, camera, split: str, size: tuple[int, int], folder: Path, workers: int, progress: bool) -> None:
    import torch
    from tqdm import tqdm

    from training.crops.reader import stream

    scores = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files(split)])
    keyed = scores.filter(pc.is_valid(scores.column("key")))
    keys = keyed.column("key").to_pylist()
    features = cell_features(keyed, camera.width, camera.height)
    cells = np.array([parse_key(k) for k in keys], np.int64).reshape(-1, 3)
    tmp = folder.with_name(folder.name + f".tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        rgb = _allocated_memmap(tmp / "rgb.npy", (len(keys),) + size + (3,))
        depth = _allocated_memmap(tmp / "depth.npy", (len(keys),) + size)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    parallax = np.zeros((len(keys), 2), np.int8)
    chunks = [keys[i:i + CHUNK] for i in range(0, len(keys), CHUNK)]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # decoding wants none; the caller's count comes back for its training (it was kept at 1: 2x per epoch)
    done = 0
    urls = [str(p) for p in version.shard_files(split)]
    try:
        with tqdm(total=len(keys), desc=f"caching {split} crops {size[0]}x{size[1]}", unit="crop", disable=not progress) as bar:
            for chunk_rgb, chunk_depth, chunk_parallax in stream(_Decode(urls, size), [[c] for c in chunks], lambda items: items[0], workers):
                n = len(chunk_rgb)
                rgb[done:done + n], depth[done:done + n], parallax[done:done + n] = chunk_rgb, chunk_depth, chunk_parallax
                done += n
                bar.update(n)
    finally:
        torch.set_num_threads(threads)
    rgb.flush()
    depth.flush()
    del rgb, depth
    np.save(tmp / "parallax.npy", parallax)
    np.save(tmp / "features.npy", features)
    np.save(tmp / "cells.npy", cells)
    (tmp / "keys.json").write_text(json.dumps(keys))
    (tmp / "meta.json").write_text(json_text({"format": CACHE_FORMAT, "version": version.info.version, "split": split,
                                              "size": list(size), "samples": len(keys), "features": list(FEATURES),
                                              "shards": _stamp(version, split)}))
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(tmp, folder)


def _current(folder: Path, version: DatasetVersion, split: str, size: tuple[int, int]) -> bool:
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except (OSError, ValueError):
        return False
    return (meta.get("format") == CACHE_FORMAT and meta.get("size") == list(size) and meta.get("features") == list(FEATURES)
            and meta.get("shards") == _stamp(version, split))


def crop_cache(version: DatasetVersion, split: str, size: tuple[int, int], workers: int = 2, progress: bool = True) -> CropCache:
    """The split's crop cache at `size` (H, W): opened, or built first when missing or stale."""
    from pipelines.config import config_from_dict

    config = config_from_dict(version.info.config)
    folder = _folder(config, version, split, size)
    if not _current(folder, version, split, size):
        _build(version, config.camera, split, tuple(size), folder, workers, progress)
    return CropCache(folder, np.array(json.loads((folder / "keys.json").read_text()), dtype=object),
                     np.load(folder / "cells.npy"), np.load(folder / "rgb.npy", mmap_mode="r"),
                     np.load(folder / "depth.npy", mmap_mode="r"), np.load(folder / "parallax.npy"),
                     np.load(folder / "features.npy"))
