"""Typed metadata of a dataset version (`info.json`) and the on-disk layout.

    from schemas.info import open_version
    version = open_version("data/default/latest")   # refuses unfinished versions
    version.info.counts.cells, version.info.grid.cols, version.scores_files()

Path templates live here as constants so that no stage spells a file name twice.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from core.errors import UserError
from core.files import check_writable, json_text, read_text, sha256_file, strict_json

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
VIEWER_DIR = "viewer"  # static HTML pages of the version (`make card`, datacards/viewer.py)
SCENES_RRD = "scenes.rrd"  # a Rerun recording of the version's scenes (`activeface-card rerun`, datacards/recording.py)
CARD_FILE = "README.md"  # the dataset card (`make card`)
WORK_DIR = ".work"  # per-scene outputs of an unfinished sweep
SPLITS = ("train", "val", "test")


class DatasetError(UserError, RuntimeError):
    """A dataset version is missing, unfinished, or inconsistent (the message says the fix)."""


class _Section:
    """An info.json section read as exactly its dataclass's fields (`KEY`: its name in the file)."""

    KEY: ClassVar[str]

    @classmethod
    def from_dict(cls, raw: dict, source: str):
        return cls(**_section(cls, raw, cls.KEY, source))


@dataclass(frozen=True)
class GridInfo(_Section):
    """info.json's `grid`: the camera grid the version was swept on."""

    KEY = "grid"

    cols: int
    rows: int
    spacing: float  # metres between cells
    distance: float  # metres from the face
    aim: str
    axes: str  # how gx and gy map to the world
    offset_h: list[float]  # metres, per column
    offset_v: list[float]  # metres, per row


@dataclass(frozen=True)
class CountsInfo:
    """info.json's `counts`: what the version holds. In the file, the scenes per split are `scenes_<split>` keys."""

    scenes: int
    cells: int
    detected: int
    shards: int
    scenes_by_split: dict[str, int] = field(default_factory=dict)  # only the splits the version has

    def to_dict(self) -> dict[str, int]:
        return {"scenes": self.scenes, "cells": self.cells, "detected": self.detected, "shards": self.shards,
                **{f"scenes_{split}": n for split, n in self.scenes_by_split.items()}}

    @classmethod
    def from_dict(cls, raw: dict, source: str) -> "CountsInfo":
        by_split = {k[len("scenes_"):]: v for k, v in raw.items() if k.startswith("scenes_")}
        unknown = sorted(f"scenes_{s}" for s in by_split if s not in SPLITS)
        if unknown:
            raise DatasetError(f"{source}: counts has unknown keys {unknown}; the version is corrupt, rebuild it (make dataset)")
        plain = {k: v for k, v in raw.items() if not k.startswith("scenes_")}
        return cls(**_section(cls, plain, "counts", source, skip=("scenes_by_split",)), scenes_by_split=by_split)


@dataclass(frozen=True)
class HumansInfo:
    """info.json's `assets.humans`: the people in the scenes."""

    path: str
    hash: str
    count: int
    source: str  # "anny" (generated) or "pack"
    license: str
    publishable: bool
    skipped: list[int]  # humans left out: a gallery view without a detection


@dataclass(frozen=True)
class ObjectsInfo:
    """info.json's `assets.objects`: the occluders."""

    path: str
    hash: str
    count: int
    sources: dict[str, Any]  # per source package: version, licence, ...
    items: list[dict[str, Any]]  # object_id, kind, source, license, size_m


@dataclass(frozen=True)
class AssetsInfo:
    humans: HumansInfo
    objects: ObjectsInfo

    @classmethod
    def from_dict(cls, raw: dict, source: str) -> "AssetsInfo":
        _section(cls, raw, "assets", source)
        parts = {}
        for name, kind in (("humans", HumansInfo), ("objects", ObjectsInfo)):
            parts[name] = _typed(kind, raw[name], f"assets.{name}", source)
        return cls(**parts)


@dataclass(frozen=True)
class SplitsInfo(_Section):
    """info.json's `splits`: which humans and objects each split drew from, and the checks made on them."""

    KEY = "splits"

    humans: dict[str, list[int]]  # split -> human ids
    objects: dict[str, list[str]]  # split -> object ids
    identity_groups: list[list[int]]  # humans that count as one identity (look-alikes, known duplicates)
    disjoint: dict[str, bool]  # humans_disjoint, identities_disjoint, objects_disjoint
    duplicates: dict[str, Any]  # the gallery's look-alike check: threshold, distances, groups found


@dataclass(frozen=True)
class FaceBackendInfo(_Section):
    """info.json's `face_backend`: the face pipeline that scored every cell (FaceBackend.describe())."""

    KEY = "face_backend"

    name: str
    detector: str
    upsample: int
    alignment: str
    embedding: str
    embedding_runtime: str
    dlib_version: str
    models: dict[str, str]  # model file -> sha256


@dataclass(frozen=True)
class ScenarioInfo(_Section):
    """info.json's `scenario`: the scenario pack the version was swept with, its content and hash (ScenarioPack.to_dict()
    and .hash), so that later stages read the version's own copy, not a file that may have moved (versions from 1.1)."""

    KEY = "scenario"

    name: str
    hash: str
    pack: dict[str, Any]


@dataclass(frozen=True)
class SplitQuality:
    """One row of info.json's `quality` (`overall` or a split): the realism report's numbers
    (pipelines/quality.py). None where a number is undefined (no detected cell, no variation)."""

    cells: int
    detected: int
    detection_rate: float | None
    spearman_score_occlusion: float | None  # over detected cells
    rank1_unoccluded: float | None  # detected cells with occlusion < 5 %
    rank1_all: float | None
    unoccluded_detected_cells: int
    mean_score_unoccluded: float | None
    mean_score_occluded: float | None
    detection_by_occlusion: dict[str, float | None]  # occlusion bin "lo-hi" -> detection rate


@dataclass(frozen=True)
class QualityGoal:
    """A realism goal of info.json's `quality.goals`: e.g. goal "<= -0.5", the measured value, met or not."""

    goal: str
    value: float | None
    met: bool


@dataclass(frozen=True)
class QualityInfo:
    """info.json's `quality`: `overall`, then one entry per split, and `goals`. In the file the splits are top-level keys."""

    splits: dict[str, SplitQuality]  # "overall" first
    goals: dict[str, QualityGoal]

    @property
    def overall(self) -> SplitQuality:
        return self.splits["overall"]

    def to_dict(self) -> dict[str, Any]:
        return {**{name: dataclasses.asdict(q) for name, q in self.splits.items()},
                "goals": {name: dataclasses.asdict(g) for name, g in self.goals.items()}}

    @classmethod
    def from_dict(cls, raw: dict, source: str) -> "QualityInfo":
        unknown = sorted(k for k in raw if k not in ("overall", "goals", *SPLITS))
        if unknown or "overall" not in raw or not isinstance(raw.get("goals"), dict):
            raise DatasetError(f"{source}: quality needs `overall` and `goals` and holds only splits besides, not {unknown}; "
                               "the version is corrupt, rebuild it (make dataset)")
        splits = {name: _typed(SplitQuality, raw[name], f"quality.{name}", source)
                  for name in ["overall"] + [k for k in raw if k not in ("overall", "goals")]}
        goals = {name: _typed(QualityGoal, goal, f"quality.goals.{name}", source) for name, goal in raw["goals"].items()}
        return cls(splits, goals)


@dataclass(frozen=True)
class LabelInfo:
    """One entry of info.json's `labels`: how a label column of labels.parquet was made (labelers/store.py)."""

    spec: dict[str, Any]  # the LabelSpec, as its to_dict()
    hash: str  # the spec's hash
    scores_hash: str  # of the score files it was made from
    rows: int  # labelled cells
    class_balance: dict[str, dict[str, dict[str, float]]]  # split -> axis (h, v) -> class -> fraction


@dataclass(frozen=True)
class FileEntry:
    """One entry of info.json's `files`: a file of the version (path relative to it), its size and sha256;
    a Parquet file also its rows, a shard its samples."""

    path: str
    sha256: str
    bytes: int
    rows: int | None = None
    samples: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    @classmethod
    def from_dict(cls, raw: dict, source: str) -> "FileEntry":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(raw) - names)
        if unknown:
            raise DatasetError(f"{source}: files entry {raw.get('path')!r} has unknown keys {unknown}; the version is corrupt, "
                               "rebuild it (make dataset)")
        return cls(**raw)


def _typed(cls, raw, name: str, source: str):
    """cls(**raw), `raw` checked to be an object holding exactly cls's fields (_section)."""
    if not isinstance(raw, dict):
        raise DatasetError(f"{source}: {name} is not an object; the version is corrupt, rebuild it (make dataset)")
    return cls(**_section(cls, raw, name, source))


def _section(cls, raw: dict, name: str, source: str, skip: tuple[str, ...] = ()) -> dict:
    """`raw` checked to hold exactly the fields of section `cls` (less `skip`), with the message a reader needs."""
    names = {f.name for f in dataclasses.fields(cls)} - set(skip)
    missing, unknown = sorted(names - set(raw)), sorted(set(raw) - names)
    if missing or unknown:
        raise DatasetError(f"{source}: {name} lacks keys {missing} or has unknown keys {unknown}; the version is corrupt, "
                           "rebuild it (make dataset)")
    return dict(raw)


@dataclass
class DatasetInfo:
    codebase_version: str
    name: str
    version: str
    config: dict[str, Any]
    seed: int
    assets: AssetsInfo
    face_backend: FaceBackendInfo
    grid: GridInfo
    splits: SplitsInfo
    counts: CountsInfo
    quality: QualityInfo
    files: list[FileEntry]
    created_at: str
    code_version: str
    labels: dict[str, LabelInfo] = field(default_factory=dict)  # label column -> how it was made
    extra: dict[str, Any] = field(default_factory=dict)
    scenario: ScenarioInfo | None = None  # None: a version made before 1.1 recorded its pack (the file it names is read)

    def label_spec(self, column: str) -> dict[str, Any]:
        """The spec a label column was made with ({} for a column this version does not hold)."""
        return self.labels[column].spec if column in self.labels else {}

    def label_hash(self, column: str) -> str:
        return self.labels[column].hash if column in self.labels else "unknown"

    def to_json(self) -> str:
        plain = {**dataclasses.asdict(self), "counts": self.counts.to_dict(), "quality": self.quality.to_dict(),
                 "files": [f.to_dict() for f in self.files]}
        if self.scenario is None:  # older versions' info.json stays byte for byte what it was
            plain.pop("scenario")
        return json_text(plain, sort_keys=True)  # allow_nan=False: a reader's strict_json accepts it

    @classmethod
    def from_json(cls, text: str, source: str) -> "DatasetInfo":
        try:
            raw = strict_json(text)
        except ValueError as exc:  # JSONDecodeError included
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
        problem = _info_problem(raw)
        if problem:
            raise DatasetError(f"{source}: {problem}; the version is corrupt, rebuild it (make dataset)")
        return cls(**{**raw, "assets": AssetsInfo.from_dict(raw["assets"], source), "grid": GridInfo.from_dict(raw["grid"], source),
                      "counts": CountsInfo.from_dict(raw["counts"], source), "splits": SplitsInfo.from_dict(raw["splits"], source),
                      "face_backend": FaceBackendInfo.from_dict(raw["face_backend"], source),
                      "quality": QualityInfo.from_dict(raw["quality"], source),
                      "files": [FileEntry.from_dict(entry, source) for entry in raw["files"]],
                      "labels": {name: _typed(LabelInfo, entry, f"labels.{name}", source) for name, entry in raw.get("labels", {}).items()},
                      "scenario": ScenarioInfo.from_dict(raw["scenario"], source) if raw.get("scenario") is not None else None})


def _count(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _info_problem(raw: dict) -> str | None:
    """The first value of info.json outside its contract, or None."""
    if not _count(raw["seed"]):
        return f"seed {raw['seed']!r} is not a non-negative integer"
    for section in ("config", "assets", "face_backend", "grid", "splits", "counts", "quality", "labels", "extra", "scenario"):
        if not isinstance(raw.get(section, {}), dict):
            return f"{section} is not an object"
    bad = [k for k, v in raw["counts"].items() if not _count(v)]
    if bad:
        return f"counts.{bad[0]} = {raw['counts'][bad[0]]!r} is not a non-negative integer"
    for key in ("cols", "rows"):
        if not (_count(raw["grid"].get(key)) and raw["grid"][key] >= 1):
            return f"grid.{key} = {raw['grid'].get(key)!r} is not a positive integer"
    if not isinstance(raw["files"], list):
        return "files is not a list"
    seen = set()
    for entry in raw["files"]:
        if not isinstance(entry, dict) or not isinstance(entry.get("path"), str):
            return f"files entry {entry!r} has no path"
        path = entry["path"]
        if path.startswith("/") or ".." in Path(path).parts:
            return f"files entry {path!r} points outside the version"
        if path in seen:
            return f"files lists {path!r} twice"
        seen.add(path)
        if not _count(entry.get("bytes")) or not (isinstance(entry.get("sha256"), str) and len(entry["sha256"]) == 64):
            return f"files entry {path!r} lacks a byte count or sha256"
    return None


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


def open_version(path: str | os.PathLike, check_files: bool = True, rewrites: tuple[str, ...] = (),
                 check_sums: bool = False) -> DatasetVersion:
    """Open a finalised version (a `latest` link is followed); unfinished ones are refused.

    With `check_files`, every file info.json lists must exist with its recorded size (a
    stat each: catches deleted and truncated files before a command writes anything).
    `rewrites` are path prefixes the calling command regenerates itself (`make labels`:
    labels.parquet; `make card`: images/), so a crash between such a file and info.json
    does not lock the command out; it validates their content instead.
    With `check_sums` (commands that write into the version: labels, card), every other listed
    file must also match its sha256, so nothing is added to a version whose data changed.
    """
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
    version = DatasetVersion(path=path, info=DatasetInfo.from_json(read_text(info_path, DatasetError, "version file"), str(info_path)))
    if check_files:
        for entry in version.info.files:
            if entry.path.startswith(rewrites):
                continue
            file = path / entry.path
            fix = f"restore it or {_remake(entry.path)}; `make verify` lists every problem"
            if not file.is_file():
                raise DatasetError(f"{file}: missing, but listed in {INFO_FILE}; {fix}")
            size = file.stat().st_size
            if size != entry.bytes:
                raise DatasetError(f"{file}: {size} bytes, {INFO_FILE} records {entry.bytes}; truncated or changed: {fix}")
            if check_sums and sha256_file(file) != entry.sha256:
                raise DatasetError(f"{file}: its sha256 is not the one {INFO_FILE} records (changed since the sweep); {fix}")
    return version


def enclosing_version(path: str | os.PathLike) -> Path | None:
    """The dataset version folder (finished or not) that `path` is or lies inside, or None."""
    path = Path(path).expanduser().resolve()
    for folder in (path, *path.parents):
        if (folder / INFO_FILE).is_file() or (folder / IN_PROGRESS_FILE).is_file():
            return folder
    return None


def refuse_inside_version(path: str | os.PathLike, flag: str) -> None:
    """DatasetError when an output folder is, or lies inside, a dataset version: only the sweep, `make labels`
    and `make card` write there, each its own files."""
    version = enclosing_version(path)
    if version is not None:
        raise DatasetError(f"{flag} {str(path)!r} lies inside the dataset version {version}; nothing but make dataset, "
                           "labels and card writes there: pass a folder outside it")


def check_output(path: str | os.PathLike, flag: str) -> None:
    """An output folder is outside every dataset version and writable (refused before any work)."""
    refuse_inside_version(path, flag)
    check_writable(path, flag)


def _remake(relative: str) -> str:
    """The command that writes a version file again."""
    if relative == LABELS_FILE:
        return "rerun `make labels`"
    if relative.startswith(IMAGES_DIR + "/"):
        return "rerun `make card`"
    return "rebuild the version (make dataset)"
