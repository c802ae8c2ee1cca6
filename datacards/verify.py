"""Verify a finished dataset version against its info.json: files, schemas, cross-table links.

    from datacards.verify import verify_version, write_stamp, verified_status
    report = verify_version("data/default/latest")
    print(report.ok, report.problems[:3], report.checked)
    write_stamp("data/default/latest", report)     # writes <version>/.verified.json
    verified_status("data/default/latest")         # 'yes (2026-12-13)', 'FAILED (...)', 'stale' or 'never'

Each problem names the file (relative to the version folder) and what is wrong, and
verification goes on after a problem, so one run lists all of them. Only write_stamp
writes anything.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import tarfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from core.explorer import ASSET_FILES, ASSETS_DIR
from core.files import json_text, sha256_file, write_text_atomic
from schemas.info import (
    CARD_FILE,
    FIGURES_DIR,
    IMAGES_DIR,
    INFO_FILE,
    LABELS_FILE,
    SCENES_FILE,
    SCENES_RRD,
    SCORES_DIR,
    SHARDS_DIR,
    VIEWER_DIR,
    DatasetError,
    DatasetVersion,
    open_version,
)
from schemas.samples import DEPTH, FACE, MEMBERS, META, decode_depth, decode_face, members, parse_key
from schemas.tables import IMAGES, LABEL_KEYS, SCENES, SCORES, SchemaError, TableSpec, label_spec_table

STAMP_FILE = ".verified.json"
DECODERS = {FACE: decode_face, DEPTH: decode_depth}
SHOWN = 5  # keys quoted per problem message


@dataclass
class VerifyReport:
    path: Path
    problems: list[str] = field(default_factory=list)
    checked: dict = field(default_factory=dict)  # what was looked at: files, bytes_hashed, tables, samples, ...
    info_sha256: str | None = None  # of info.json when verification started

    @property
    def ok(self) -> bool:
        return not self.problems

    def count(self, what: str, n: int = 1) -> None:
        self.checked[what] = self.checked.get(what, 0) + n

    def many(self, where: str, what: str, keys: list) -> None:
        """One problem for a list of keys: count, then the first few."""
        if keys:
            shown = ", ".join(str(k) for k in keys[:SHOWN]) + (", ..." if len(keys) > SHOWN else "")
            self.problems.append(f"{where}: {len(keys)} {what}: {shown}")


def verify_version(path: str | os.PathLike) -> VerifyReport:
    """Check every file, table and link of a finished version; never raises for a broken version."""
    report = VerifyReport(path=Path(path))
    try:
        version = open_version(path, check_files=False)  # checked below, every problem listed
    except DatasetError as exc:
        report.problems.append(f"{INFO_FILE}: {exc}")
        return report
    report.path = version.path
    report.info_sha256 = sha256_file(version.path / INFO_FILE)
    entries = {e.path: e for e in version.info.files}
    _check_files(version, entries, report)

    scenes = _read(version, SCENES_FILE, SCENES, entries, report)
    scores = [(f"{SCORES_DIR}/{p.name}", p.name.split("-")[0], _read(version, f"{SCORES_DIR}/{p.name}", SCORES, entries, report))
              for p in version.scores_files()]  # (relative path, split, table)
    if not scores:
        report.problems.append(f"{SCORES_DIR}/: no score tables")
    labels = _read(version, LABELS_FILE, None, entries, report) if (version.path / LABELS_FILE).exists() else None
    if any(table is None for _, _, table in scores):
        report.checked["skipped"] = ["cross checks with scores (a score table is unreadable)"]
        return report
    sampled, cells = _index_scores(scores, report)
    detected = {k: v for k, v in sampled.items() if v[0]["detected"]}
    _check_shards(version, entries, sampled, report)
    _check_image_mirror(version, entries, detected, report)
    if labels is not None:
        _check_labels(version, labels, sampled, cells, report)
    if scenes is not None:
        _check_scenes(scenes, scores, report)
    actual = {"cells": sum(t.num_rows for _, _, t in scores), "detected": len(detected)}
    for name, value in actual.items():
        if getattr(version.info.counts, name) != value:
            report.problems.append(f"{INFO_FILE}: counts.{name} is {getattr(version.info.counts, name)} but the score tables hold {value}")
    return report


def _check_files(version: DatasetVersion, entries: dict, report: VerifyReport) -> None:
    for rel, entry in entries.items():
        path = version.path / str(rel)
        report.count("files")
        if not path.is_file():
            report.problems.append(f"{rel}: missing (listed in {INFO_FILE})")
            continue
        size = path.stat().st_size
        report.count("bytes", size)
        if size != entry.bytes:
            report.problems.append(f"{rel}: sha256 mismatch, {size} bytes where {INFO_FILE} records {entry.bytes} "
                                   "(file changed since the sweep)")
        elif sha256_file(path) != entry.sha256:
            report.problems.append(f"{rel}: sha256 mismatch (file changed since the sweep)")
        if entry.rows is not None:  # any listed Parquet file, including ones no check below reads
            try:
                rows = pq.ParquetFile(path).metadata.num_rows
            except (pa.ArrowException, OSError):
                rows = "unreadable"
            if rows != entry.rows:
                report.problems.append(f"{rel}: {rows} rows where {INFO_FILE} records {entry.rows}")
    owned = {INFO_FILE, CARD_FILE, STAMP_FILE, SCENES_RRD}  # written by the sweep, `make card`, verify and `activeface-card rerun`
    for path in sorted(p for p in version.path.rglob("*") if p.is_file() or p.is_symlink()):
        rel = str(path.relative_to(version.path))
        if rel in entries or rel in owned or (rel.startswith(f"{FIGURES_DIR}/") and path.suffix == ".png") \
                or (rel.startswith(f"{VIEWER_DIR}/") and path.suffix in (".html", ".png", ".jpg")) \
                or rel in {f"{VIEWER_DIR}/{ASSETS_DIR}/{name}" for name in ASSET_FILES}:
            continue
        report.problems.append(f"{rel}: not listed in {INFO_FILE} files (added or left over after the sweep)")


def _read(version: DatasetVersion, rel: str, spec: TableSpec | None, entries: dict, report: VerifyReport) -> pa.Table | None:
    """The table, validated against spec (None: labels, from its columns); None when unusable for cross checks."""
    path = version.path / rel
    if not path.is_file():
        if rel not in entries:  # listed files that are missing were reported already
            report.problems.append(f"{rel}: missing")
        return None
    try:
        table = pq.read_table(path).replace_schema_metadata(None)
    except (pa.ArrowException, OSError) as exc:
        report.problems.append(f"{rel}: not a readable Parquet file ({exc})")
        return None
    report.count("tables")
    spec = spec or label_spec_table([n for n in table.column_names if n not in LABEL_KEYS])
    try:
        spec.validate(table, rel)
    except SchemaError as exc:
        report.problems.append(str(exc))
    return table if table.column_names == spec.names else None


def _check_image_mirror(version: DatasetVersion, entries: dict, detected: dict, report: VerifyReport) -> None:
    """images/*.parquet (written by `make card`) must hold exactly the detected cells."""
    files = sorted((version.path / IMAGES_DIR).glob("*.parquet"))
    if not files:
        return
    keys: list[str] = []
    for path in files:
        table = _read(version, f"{IMAGES_DIR}/{path.name}", IMAGES, entries, report)
        if table is not None:
            keys += table.column("key").to_pylist()
    report.many(IMAGES_DIR + "/", "keys with no detected score row", sorted(set(keys) - set(detected)))
    report.many(IMAGES_DIR + "/", "detected cells missing from the mirror (rerun `make card`)", sorted(set(detected) - set(keys)))


def _index_scores(scores: list, report: VerifyReport) -> tuple[dict, set]:
    """({key: (row, scores file, split)} of rows with a sample: every detected row, and undetected rows
    with a key (face.undetected_crops), {(scene_id, gy, gx)} of all rows)."""
    sampled, cells = {}, set()
    for rel, split, table in scores:
        report.count("score_rows", table.num_rows)
        cells.update(zip(*(table.column(c).to_pylist() for c in ("scene_id", "gy", "gx"))))
        bad_keys, repeated = [], []
        keyed = pc.or_(table.column("detected"), pc.is_valid(table.column("key")))
        for row in table.filter(keyed).to_pylist():
            key, cell = row["key"], (row["scene_id"], row["gy"], row["gx"])
            if key is None or _parse(key) != cell:
                bad_keys.append(f"{cell}={key}")
            elif key in sampled:
                repeated.append(key)
            else:
                sampled[key] = (row, rel, split)
        report.many(rel, "rows whose key is missing (detected) or does not match scene_id/gy/gx", bad_keys)
        report.many(rel, "keys on more than one row", repeated)
    report.count("detected", sum(1 for row, _, _ in sampled.values() if row["detected"]))
    report.count("undetected_samples", sum(1 for row, _, _ in sampled.values() if not row["detected"]))
    return sampled, cells


def _parse(key: str) -> tuple[int, int, int] | None:
    try:
        return parse_key(key)
    except ValueError:
        return None


def _tar_samples(path: Path) -> tuple[list[tuple[str, dict]], list[str]]:
    """([(key, {member: bytes or size})], problems) in file order; json members are read, others sized."""
    samples, problems = [], []
    with tarfile.open(path) as tar:
        for key, member, info in members(tar):  # a name without extension shows as an unexpected '' member
            if not samples or samples[-1][0] != key:
                samples.append((key, {}))
            if member in samples[-1][1]:
                problems.append(f"{info.name} (duplicate member)")
            data = tar.extractfile(info).read()
            if member in DECODERS and data and not _decodes(member, data):
                problems.append(f"{info.name} (does not decode as an image)")
            samples[-1][1][member] = data if member == META else len(data)
    return samples, problems


def _decodes(member: str, data: bytes) -> bool:
    try:
        DECODERS[member](data)
        return True
    except ValueError:
        return False


def _check_shards(version: DatasetVersion, entries: dict, sampled: dict, report: VerifyReport) -> None:
    seen: dict[str, str] = {}  # key -> shard holding its first sample
    for path in version.shard_files():
        rel, split = f"{SHARDS_DIR}/{path.name}", path.name.split("-")[0]
        try:
            samples, member_problems = _tar_samples(path)
        except (tarfile.TarError, OSError) as exc:
            report.problems.append(f"{rel}: not a readable tar ({exc})")
            continue
        report.count("shards")
        report.count("samples", len(samples))
        recorded = entries[rel].samples if rel in entries else None
        if recorded is not None and recorded != len(samples):
            report.problems.append(f"{rel}: {len(samples)} samples where {INFO_FILE} records {recorded}")
        duplicates, extra, other_split, members, differ = [], [], [], list(member_problems), []
        for key, parts in samples:
            if key in seen:
                duplicates.append(f"{key} (also in {seen[key]})")
                continue
            seen[key] = rel
            wrong = {"missing": [m for m in MEMBERS if m not in parts], "unexpected": sorted(set(parts) - set(MEMBERS)),
                     "empty": [m for m in MEMBERS if parts.get(m) in (0, b"")]}
            if any(wrong.values()):
                members.append(f"{key} {({k: v for k, v in wrong.items() if v})}")
            if key not in sampled:
                extra.append(key)
                continue
            row, _, row_split = sampled[key]
            if row_split != split:
                other_split.append(f"{key} (its score row is in split {row_split})")
            if "json" in parts:
                fields = _json_differences(parts["json"], row)
                if fields:
                    differ.append(f"{key} {fields}")
        report.many(rel, "duplicate samples", duplicates)
        report.many(rel, "extra samples with no score row keyed to them", extra)
        report.many(rel, "samples in the wrong split", other_split)
        report.many(rel, "samples with wrong members", members)
        report.many(rel, "samples whose json differs from the score row (fields)", differ)
    lacking: dict[tuple[str, str], list[str]] = {}  # (scores file, split) -> keys
    for key, (_, rel, split) in sampled.items():
        if key not in seen:
            lacking.setdefault((rel, split), []).append(key)
    for (rel, split), keys in lacking.items():
        report.many(rel, f"cells with a sample key but no sample in {SHARDS_DIR}/{split}-*.tar", keys)


def _json_differences(raw: bytes, row: dict) -> list[str]:
    try:
        stored = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return ["<not valid JSON>"]
    if not isinstance(stored, dict):
        return ["<not a JSON object>"]
    return sorted(k for k in set(stored) | set(row) if stored.get(k, "<absent>") != row.get(k, "<absent>"))


def _check_labels(version: DatasetVersion, labels: pa.Table, sampled: dict, cells: set, report: VerifyReport) -> None:
    report.count("label_rows", labels.num_rows)
    columns = [n for n in labels.column_names if n not in LABEL_KEYS]
    report.many(LABELS_FILE, f"columns with no entry under labels in {INFO_FILE}", [n for n in columns if n not in version.info.labels])
    report.many(INFO_FILE, f"labels with no column in {LABELS_FILE}", [n for n in version.info.labels if n not in columns])
    keys = labels.column("key").to_pylist()
    label_cells = list(zip(*(labels.column(c).to_pylist() for c in ("scene_id", "gy", "gx"))))
    report.many(LABELS_FILE, "duplicate label keys", sorted(k for k, n in Counter(keys).items() if n > 1))
    report.many(LABELS_FILE, "label rows whose key does not match scene_id/gy/gx",
                [k for k, c in zip(keys, label_cells) if k is None or _parse(k) != c])
    report.many(LABELS_FILE, "label rows of cells with no score row",
                [k for k, c in zip(keys, label_cells) if c not in cells])
    report.many(LABELS_FILE, "label rows of cells without a sample",
                [k for k, c in zip(keys, label_cells) if c in cells and k not in sampled])


def _check_scenes(scenes: pa.Table, scores: list, report: VerifyReport) -> None:
    report.count("scenes", scenes.num_rows)
    rows = scenes.select(["scene_id", "split", "grid_rows", "grid_cols"]).to_pylist()
    split_of = {r["scene_id"]: r["split"] for r in rows}
    counts: Counter = Counter()
    for rel, split, table in scores:
        ids = Counter(table.column("scene_id").to_pylist())
        counts.update(ids)
        report.many(rel, "scene ids not in scenes.parquet", sorted(s for s in ids if s not in split_of))
        report.many(rel, f"scenes that {SCENES_FILE} puts in another split than {split!r}",
                    sorted(s for s in ids if s in split_of and split_of[s] != split))
    wrong = [f"{r['scene_id']} ({counts[r['scene_id']]} rows, expected {r['grid_rows']}x{r['grid_cols']})"
             for r in rows if counts[r["scene_id"]] != r["grid_rows"] * r["grid_cols"]]
    report.many(SCENES_FILE, "scenes whose score row count is not grid_rows x grid_cols", wrong)


def write_stamp(version: str | os.PathLike, report: VerifyReport) -> Path | None:
    """Record the outcome in <version>/.verified.json, tied to the info.json it verified (None: no info.json)."""
    path = Path(version).resolve()
    if not (path / INFO_FILE).is_file():  # a missing or unfinished version: nothing to tie a stamp to
        return None
    info_sha = report.info_sha256 or sha256_file(path / INFO_FILE)
    stamp = {"ok": report.ok, "problems": len(report.problems), "info_sha256": info_sha,
             "verified_at": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")}
    write_text_atomic(path / STAMP_FILE, json_text(stamp, sort_keys=True))
    return path / STAMP_FILE


def verified_status(version_path: str | os.PathLike) -> str:
    """'yes (<date>)', 'FAILED (<date>)', 'stale' (info.json changed since) or 'never'."""
    path = Path(version_path)
    try:
        stamp = json.loads((path / STAMP_FILE).read_text())
        ok, info_sha, date = bool(stamp["ok"]), stamp["info_sha256"], str(stamp["verified_at"])[:10]
    except (OSError, ValueError, KeyError, TypeError):
        return "never"
    info = path / INFO_FILE
    if not info.is_file() or sha256_file(info) != info_sha:
        return "stale"
    return f"{'yes' if ok else 'FAILED'} ({date})"
