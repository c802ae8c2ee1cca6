"""labels.parquet of a dataset version: add or replace columns atomically, with lineage.

    from labelers.store import apply_specs, check_labels
    apply_specs(version, {"ds": spec})     # adds/replaces the ds column, keeps the others
    problems = check_labels(version)        # stale columns (older spec or other scores)

Each column's full spec, its hash and the hash of the scores it was computed from are
stored in the Parquet key-value metadata and in info.json under `labels`.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import polars as pl
import pyarrow as pa

from core.files import sha256_file, write_text_atomic
from labelers.engine import LabelError, cell_key_columns, label_table, score_grids
from labelers.spec import LabelSpec, builtin_specs
from schemas.failpoints import hit
from schemas.info import INFO_FILE, LABELS_FILE, SCORES_DIR, DatasetVersion, FileEntry, LabelInfo
from schemas.tables import LABEL_KEYS, SCORES, label_spec_table, label_vectors, read_label_table, read_table, scene_splits, write_table

META_PREFIX = "activeface.label."
KEYS = list(LABEL_KEYS)


def scores_hash(version: DatasetVersion) -> str:
    """Hash of the score files the labels derive from (their sha256 in info.json)."""
    entries = sorted((f.path, f.sha256) for f in version.info.files if f.path.startswith(SCORES_DIR + "/"))
    return hashlib.sha256(json.dumps(entries).encode()).hexdigest()[:16]


def read_scores(version: DatasetVersion) -> pa.Table:
    files = version.scores_files()
    if not files:
        raise LabelError(f"{version.path}: no score tables under scores/; build the version with `make dataset`")
    return pa.concat_tables([read_table(p, SCORES).replace_schema_metadata(None) for p in files])


def read_labels(version: DatasetVersion) -> tuple[pa.Table | None, dict[str, dict]]:
    """(labels table or None, {column: stored lineage}) of a version."""
    path = version.file(LABELS_FILE)
    if not path.exists() and not version.info.labels:
        return None, {}
    table = read_label_table(path, list(version.info.labels))
    meta = table.schema.metadata or {}
    lineage = {k.decode()[len(META_PREFIX):]: json.loads(v) for k, v in meta.items() if k.decode().startswith(META_PREFIX)}
    return table.replace_schema_metadata(None), lineage


def class_balance(table: pa.Table, name: str, split_of: dict[int, str]) -> dict:
    """Fraction of [negative, none, positive] decisions per split and axis (soft ties count as none)."""
    column = table.column(name)
    valid = np.asarray(column.is_valid())
    decisions = {}
    for axis in ("h", "v"):  # the decision per cell is array maths; counting per split is a group_by
        probs = label_vectors(column, axis)[0][valid]
        decision = np.where(probs[:, 0] > probs[:, 2], 0, np.where(probs[:, 2] > probs[:, 0], 2, 1))
        decision[probs[:, 1] == 1] = 1
        decisions[axis] = decision.astype(np.int8)
    splits = pl.DataFrame({"scene_id": list(split_of), "split": list(split_of.values())},
                          schema={"scene_id": pl.Int64, "split": pl.String})
    cells = pl.DataFrame({"scene_id": pl.Series(np.asarray(table.column("scene_id"))[valid]).cast(pl.Int64), **decisions})
    counts = (cells.join(splits, on="scene_id", how="left").unpivot(index="split", on=["h", "v"], variable_name="axis", value_name="class")
              .group_by("split", "axis", "class").len().with_columns(fraction=pl.col("len") / pl.col("len").sum().over("split", "axis")))
    out: dict = {}
    for split in sorted(counts["split"].unique().to_list()):
        for axis in ("h", "v"):
            mine = dict(counts.filter((pl.col("split") == split) & (pl.col("axis") == axis)).select("class", "fraction").iter_rows())
            out.setdefault(split, {})[axis] = {c: round(float(mine.get(i, 0.0)), 4) for i, c in enumerate(("negative", "none", "positive"))}
    return out


def apply_specs(version: DatasetVersion, specs: dict[str, LabelSpec]) -> pa.Table:
    """Compute the columns of `specs` and merge them into labels.parquet; returns the whole table."""
    lost = [name for name, spec in specs.items() if spec.label_undetected]
    if lost and not version.info.config.get("face", {}).get("undetected_crops"):
        raise LabelError(f"{version.path}: {lost[0]!r} labels undetected cells, but this version stores no crops for them; "
                         "sweep one with --set face.undetected_crops=true")
    grids = score_grids(read_scores(version))
    new = label_table(grids, specs)
    existing, lineage = read_labels(version)
    names = list(specs)
    if existing is not None:
        previous = [n for n in existing.column_names if n not in KEYS]
        kept = [n for n in previous if n not in specs]
        if kept:
            new = _merge(existing.select(KEYS + kept), new)
        names = previous + [n for n in specs if n not in previous]  # replaced columns keep their place
    source = scores_hash(version)
    for name, spec in specs.items():
        lineage[name] = {"spec": spec.to_dict(), "hash": spec.hash, "scores_hash": source}
    lineage = {n: lineage[n] for n in names}
    table = new.select(KEYS + names).cast(label_spec_table(names).schema)
    path = write_table(table, version.file(LABELS_FILE), label_spec_table(names),
                       metadata={META_PREFIX + n: json.dumps(v, sort_keys=True) for n, v in lineage.items()})
    hit("labels_write")  # labels.parquet replaced, info.json not yet updated
    _update_info(version, table, lineage, path)
    return table


def _cell_codes(table: pa.Table) -> np.ndarray:
    scene, gy, gx = (table.column(c).to_numpy().astype(np.int64) for c in ("scene_id", "gy", "gx"))
    return (scene * 100 + gy) * 100 + gx  # sorts like (scene_id, gy, gx)


def _merge(old: pa.Table, new: pa.Table) -> pa.Table:
    """Outer merge on the cell: every cell of either table, each column null where its table lacks the cell."""
    old_codes, new_codes = _cell_codes(old), _cell_codes(new)
    cells = np.union1d(old_codes, new_codes)
    columns = {}
    for table, codes in ((old, old_codes), (new, new_codes)):
        where = np.searchsorted(codes, cells)
        found = (where < len(codes)) & (codes[np.minimum(where, len(codes) - 1)] == cells)
        take = pa.array(np.where(found, where, 0), mask=~found)
        for name in table.column_names:
            if name in KEYS:
                continue
            columns[name] = table.column(name).take(take)
    keys = cell_key_columns(cells // 10000, (cells // 100) % 100, cells % 100)
    return pa.table({**keys, **columns})


def _update_info(version: DatasetVersion, table: pa.Table, lineage: dict, path) -> None:
    split_of = scene_splits(version)
    info = version.info
    info.labels = {n: LabelInfo(**lineage[n], rows=int(np.asarray(table.column(n).is_valid()).sum()),
                                class_balance=class_balance(table, n, split_of)) for n in lineage}
    entry = FileEntry(LABELS_FILE, sha256_file(path), path.stat().st_size, rows=table.num_rows)
    info.files = [f for f in info.files if f.path != LABELS_FILE] + [entry]
    write_text_atomic(version.file(INFO_FILE), info.to_json())


def check_labels(version: DatasetVersion, specs: dict[str, LabelSpec] | None = None) -> list[str]:
    """Problems with the stored columns: missing file, older spec than the current one, other scores."""
    current = builtin_specs() | (specs or {})
    table, lineage = read_labels(version)
    if table is None:
        return [f"{version.path / LABELS_FILE}: no labels yet; run `make labels METHOD=all`"]
    problems = []
    source = scores_hash(version)
    for name in [n for n in table.column_names if n not in KEYS]:
        stored = lineage.get(name)
        if stored is None:
            problems.append(f"column {name!r}: no lineage metadata; recompute it with `make labels METHOD={name}`")
            continue
        if name in current and stored["hash"] != current[name].hash:
            problems.append(f"column {name!r}: stale, computed from spec {stored['hash']} but the current spec is {current[name].hash}; rerun `make labels METHOD={name}`")
        if stored.get("scores_hash") != source:
            problems.append(f"column {name!r}: stale, computed from other score tables; rerun `make labels METHOD={name}`")
    return problems
