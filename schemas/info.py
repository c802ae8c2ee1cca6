"""Typed metadata of a dataset version (`info.json`) and the on-disk layout.

    from schemas.info import open_version
    version = open_version("data/default/latest")   # refuses unfinished versions
    version.info.counts, version.scores_files()

Path templates live here as constants so that no stage spells a file name twice.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CODEBASE_VERSION = "v1.0"  # bump when a table or file contract changes incompatibly

INFO_FILE = "info.json"
IN_PROGRESS_FILE = ".in_progress.json"
SCENES_FILE = "scenes.parquet"
SCORES_DIR = "scores"
SCORES_FILE = "scores/{split}-{part:05d}.parquet"
SHARDS_DIR = "shards"
SHARD_PATTERN = "shards/{split}-%06d.tar"
LABELS_FILE = "labels.parquet"
IMAGES_DIR = "images"
IMAGES_FILE = "images/{split}-{part:05d}.parquet"  # Parquet mirror of the shards, for `datasets`
FIGURES_DIR = "figures"
WORK_DIR = ".work"  # per-scene outputs of an unfinished sweep
SPLITS = ("train", "val", "test")


class DatasetError(RuntimeError):
    """A dataset version is missing, unfinished, or inconsistent (the message says the fix)."""


@dataclass
class DatasetInfo:
    codebase_version: str
    name: str
    version: str
    config: dict[str, Any]
    seed: int
    assets: dict[str, Any]
    face_backend: dict[str, Any]
    grid: dict[str, Any]
    splits: dict[str, Any]
    counts: dict[str, Any]
    quality: dict[str, Any]
    files: list[dict[str, Any]]
    created_at: str
    code_version: str
    labels: dict[str, Any] = field(default_factory=dict)  # method -> spec, hash, class balance
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str, source: str) -> "DatasetInfo":
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{source}: not valid JSON ({exc}); the version is corrupt, rebuild it") from exc
        if not isinstance(raw, dict):
            raise DatasetError(f"{source}: expected a JSON object")
        names = {f.name for f in dataclasses.fields(cls)}
        required = {f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
        missing, unknown = sorted(required - set(raw)), sorted(set(raw) - names)
        if missing or unknown:
            raise DatasetError(f"{source}: missing keys {missing}, unknown keys {unknown}")
        if raw["codebase_version"] != CODEBASE_VERSION:
            raise DatasetError(
                f"{source}: codebase_version {raw['codebase_version']!r} is not {CODEBASE_VERSION!r}; "
                "rebuild the dataset with this code (make dataset) or check out a matching release"
            )
        return cls(**raw)


def write_text_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def sha256_file(path: Path, chunk: int = 1 << 20) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class DatasetVersion:
    """A finalised dataset version directory."""

    path: Path
    info: DatasetInfo

    def file(self, relative: str) -> Path:
        return self.path / relative

    def scores_files(self, split: str | None = None) -> list[Path]:
        pattern = f"{split}-*.parquet" if split else "*.parquet"
        return sorted((self.path / SCORES_DIR).glob(pattern))

    def shard_files(self, split: str | None = None) -> list[Path]:
        pattern = f"{split}-*.tar" if split else "*.tar"
        return sorted((self.path / SHARDS_DIR).glob(pattern))


def open_version(path: str | os.PathLike) -> DatasetVersion:
    """Open a finalised version (a `latest` link is followed); unfinished ones are refused."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: no dataset version here; build one with `make dataset` (or pass DATA=<version dir>)")
    path = path.resolve()
    if (path / IN_PROGRESS_FILE).exists():
        raise DatasetError(
            f"{path}: this sweep has not finished; rerun the same `make dataset` command to resume it"
        )
    info_path = path / INFO_FILE
    if not info_path.is_file():
        raise DatasetError(f"{path}: no {INFO_FILE}; this is not a finished dataset version (run `make dataset`)")
    return DatasetVersion(path=path, info=DatasetInfo.from_json(info_path.read_text(), str(info_path)))
