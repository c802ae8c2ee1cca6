"""Parquet mirror of the WebDataset shards, so that `datasets.load_dataset(dir, "images")` works.

    from datacards.images import write_image_mirror
    files = write_image_mirror(version)      # images/<split>-00000.parquet, listed in info.json

`datasets` picks one builder for a whole folder (Parquet here), so the shards cannot be a
config of the same card; this mirror holds the same bytes (face.jpg, depth.png) with the
key, score and occlusion of each sample. Training streams the shards, not the mirror.
"""

from __future__ import annotations

import pyarrow.parquet as pq

from core.files import sha256_file, strict_json, write_text_atomic
from schemas.info import IMAGES_DIR, IMAGES_FILE, INFO_FILE, SPLITS, DatasetVersion, FileEntry
from schemas.samples import DEPTH, FACE, META, ShardError, is_whole, parse_key, read_samples
from schemas.tables import IMAGES, write_table

ROWS_PER_FILE = 1000


def checked_sample(sample: dict, shard) -> dict:
    """The score row of a sample; ShardError when a member is missing, unreadable or not the format readers decode."""
    key = sample["__key__"]
    fix = "rebuild the version (make dataset); `make verify` lists every problem"
    missing = [m for m in (META, FACE, DEPTH) if m not in sample]
    if missing:
        raise ShardError(f"{shard}: sample {key} lacks {missing[0]}; {fix}")
    try:
        row = strict_json(sample[META].decode("utf-8"))
    except ValueError as exc:  # UnicodeDecodeError and JSONDecodeError included
        raise ShardError(f"{shard}: sample {key}.json is unreadable ({exc}); {fix}") from exc
    if not isinstance(row, dict) or not {"detected", "score", "occlusion"} <= set(row):
        raise ShardError(f"{shard}: sample {key}.json lacks detected, score or occlusion; {fix}")
    if not is_whole(FACE, sample[FACE]):
        raise ShardError(f"{shard}: sample {key}.{FACE} is not a whole JPEG image (the card would mirror bytes no reader decodes); {fix}")
    if not is_whole(DEPTH, sample[DEPTH]):
        raise ShardError(f"{shard}: sample {key}.{DEPTH} is not a whole PNG image; {fix}")
    return row


def _rows(version: DatasetVersion, split: str):
    for shard in version.shard_files(split):
        for sample in read_samples(shard):
            row = checked_sample(sample, shard)
            if not row["detected"]:  # crops of undetected cells (face.undetected_crops) stay in the shards only
                continue
            scene_id, gy, gx = parse_key(sample["__key__"])
            yield {"scene_id": scene_id, "gx": gx, "gy": gy, "key": sample["__key__"], "score": row["score"],
                   "occlusion": row["occlusion"], "face": {"bytes": sample[FACE], "path": None},
                   "depth": {"bytes": sample[DEPTH], "path": None}}


def mirror_is_current(version: DatasetVersion) -> bool:
    """The mirror listed in info.json exists with the recorded sizes (shards are immutable)."""
    entries = [f for f in version.info.files if f.path.startswith(f"{IMAGES_DIR}/")]
    return (sum(f.rows or 0 for f in entries) == version.info.counts.detected
            and all(version.file(f.path).is_file() and version.file(f.path).stat().st_size == f.bytes for f in entries))


def write_image_mirror(version: DatasetVersion, force: bool = False) -> list:
    """(Re)write images/*.parquet from the shards and record them in info.json."""
    folder = version.file(IMAGES_DIR)
    if not force and mirror_is_current(version):
        return [version.file(f.path) for f in version.info.files if f.path.startswith(f"{IMAGES_DIR}/")]
    for shard in version.shard_files():  # every sample checked before the first file is replaced
        for sample in read_samples(shard):
            checked_sample(sample, shard)
    written = []
    for split in SPLITS:
        batch, part = [], 0
        for row in _rows(version, split):
            batch.append(row)
            if len(batch) == ROWS_PER_FILE:
                written.append(write_table(IMAGES.from_rows(batch), version.file(IMAGES_FILE.format(split=split, part=part)), IMAGES))
                batch, part = [], part + 1
        if batch:
            written.append(write_table(IMAGES.from_rows(batch), version.file(IMAGES_FILE.format(split=split, part=part)), IMAGES))
    for stale in folder.glob("*.parquet") if folder.exists() else []:
        if stale not in written:
            stale.unlink()
    info = version.info
    entries = [FileEntry(str(p.relative_to(version.path)), sha256_file(p), p.stat().st_size, rows=pq.ParquetFile(p).metadata.num_rows)
               for p in written]
    info.files = [f for f in info.files if not f.path.startswith(f"{IMAGES_DIR}/")] + entries
    write_text_atomic(version.file(INFO_FILE), info.to_json())
    return written
