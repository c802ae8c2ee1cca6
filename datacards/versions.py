"""List the dataset versions under an output root, and diff two of them.

    from pathlib import Path
    from datacards.versions import list_versions, format_versions, diff_versions, format_diff
    print(format_versions(list_versions(Path("data"), "default")))
    print(format_diff(diff_versions(Path("data/default/v1.0.0-aaaaaaaa"), Path("data/default/latest"))))

A version is a folder `<root>/<name>/v*`: finished ones hold info.json, unfinished ones
hold `.in_progress.json` (the config and start time) and are listed as "in progress".
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from datacards.verify import verified_status
from schemas.info import CARD_FILE, IN_PROGRESS_FILE, INFO_FILE, SPLITS, DatasetError, open_version

COLUMNS = ("name", "id", "created_at", "status", "scenes", "grid", "seed", "scenario", "cells", "detected", "card", "verified")


def list_versions(root: Path, name: str | None = None) -> list[dict]:
    """One dict per version folder of `name` (every name when None), sorted by name then creation time."""
    root = Path(root)
    if name is not None:
        names = [root / name]
    else:
        names = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")) if root.is_dir() else []
    rows = []
    for name_dir in names:
        latest = (name_dir / "latest").resolve() if (name_dir / "latest").is_symlink() else None
        for path in sorted(p for p in name_dir.glob("v*") if p.is_dir()):
            row = _version_row(path)
            row["latest"] = path.resolve() == latest
            rows.append(row)
    return sorted(rows, key=lambda r: (r["name"], r["created_at"] or "", r["id"]))


def _version_row(path: Path) -> dict:
    row = {"name": path.parent.name, "id": path.name, "path": str(path), "created_at": None, "status": "done",
           "scenes": {}, "grid": "", "seed": None, "scenario": None, "cells": None, "detected": None,
           "card": (path / CARD_FILE).is_file(), "verified": verified_status(path)}
    marker = path / IN_PROGRESS_FILE
    if marker.exists():
        try:
            progress = json.loads(marker.read_text())
        except (OSError, ValueError):
            progress = {}
        row.update(status="in progress", created_at=progress.get("started_at"))
        row.update(_config_summary(progress.get("config") or {}))
        return row
    if not (path / INFO_FILE).is_file():
        row["status"] = f"broken (no {INFO_FILE})"
        return row
    try:
        info = open_version(path).info
    except DatasetError as exc:
        row["status"] = f"broken ({exc})"
        return row
    row.update(name=info.name, created_at=info.created_at, cells=info.counts.cells,
               detected=info.counts.detected)
    row.update(_config_summary(info.config))
    return row


def _config_summary(config: dict) -> dict:
    splits, grid = config.get("splits", {}), config.get("grid", {})
    return {"scenes": {s: splits.get(f"{s}_scenes", 0) for s in SPLITS},
            "grid": f"{grid.get('cols', '?')}x{grid.get('rows', '?')}" if grid else "",
            "seed": config.get("dataset", {}).get("seed"), "scenario": config.get("scene", {}).get("scenario")}


def format_versions(rows: list[dict]) -> str:
    """An aligned text table of list_versions rows (scenes as train/val/test, grid as cols x rows)."""
    if not rows:
        return "no dataset versions found"
    cells = [list(COLUMNS)]
    for row in rows:
        shown = dict(row)
        shown["id"] = row["id"] + (" (latest)" if row.get("latest") else "")
        shown["scenes"] = "/".join(str(row["scenes"].get(s, 0)) for s in SPLITS) if row["scenes"] else ""
        shown["card"] = "yes" if row["card"] else "no"
        cells.append(["-" if shown.get(c) in (None, "") else str(shown[c]) for c in COLUMNS])
    cells[0][COLUMNS.index("scenes")] = "scenes (train/val/test)"
    widths = [max(len(line[i]) for line in cells) for i in range(len(COLUMNS))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(line, widths)).rstrip() for line in cells)


def flatten(data: dict, prefix: str = "") -> dict:
    """{'grid': {'cols': 20}} -> {'grid.cols': 20}; lists are values."""
    out = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _changes(old: dict, new: dict) -> dict:
    return {k: (old.get(k), new.get(k)) for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)}


def diff_versions(a: Path, b: Path) -> dict:
    """What changed from version a to version b (finished versions; raises DatasetError otherwise).

    config and counts hold only changed keys (old, new); quality holds every number of
    quality.overall (old, new); labels lists added, removed and changed (by spec hash) columns.
    """
    old, new = open_version(a).info, open_version(b).info
    quality_old = {k: v for k, v in flatten(dataclasses.asdict(old.quality.overall)).items() if _is_number(v)}
    quality_new = {k: v for k, v in flatten(dataclasses.asdict(new.quality.overall)).items() if _is_number(v)}
    labels_changed = {n: (old.labels[n].hash, new.labels[n].hash) for n in sorted(set(old.labels) & set(new.labels))
                      if old.labels[n].hash != new.labels[n].hash}
    return {
        "a": f"{old.name}/{old.version}", "b": f"{new.name}/{new.version}",
        "config": _changes(flatten(old.config), flatten(new.config)),
        "inputs": _changes(_inputs(old), _inputs(new)),
        "counts": _changes(old.counts.to_dict(), new.counts.to_dict()),
        "quality": {k: (quality_old.get(k), quality_new.get(k)) for k in sorted(set(quality_old) | set(quality_new))},
        "labels": {"added": sorted(set(new.labels) - set(old.labels)), "removed": sorted(set(old.labels) - set(new.labels)),
                   "changed": labels_changed},
    }


def _inputs(info) -> dict:
    """Hashes of what the data was made from, besides the config."""
    out = {"code_version": info.code_version}
    for kind in ("humans", "objects"):
        out[f"assets.{kind}.hash"] = getattr(info.assets, kind).hash
    for model, digest in info.face_backend.models.items():
        out[f"face_backend.models.{model}"] = digest
    return out


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def format_diff(d: dict) -> str:
    """Text of a diff_versions result, one section per kind of change."""
    lines = [f"{d['a']} -> {d['b']}"]
    for section in ("config", "inputs", "counts"):
        lines.append(f"{section}:" + ("" if d[section] else " no changes"))
        lines += [f"  {k}: {_show(o)} -> {_show(n)}" for k, (o, n) in d[section].items()]
    lines.append("quality (overall):" + ("" if d["quality"] else " none recorded"))
    for key, (o, n) in d["quality"].items():
        if o == n:
            note = "  (same)"
        else:
            note = f" ({n - o:+.4g})" if o is not None and n is not None else ""
        lines.append(f"  {key}: {_show(o)} -> {_show(n)}{note}")
    labels = d["labels"]
    lines.append("labels:" + ("" if any(labels.values()) else " no changes"))
    if labels["added"]:
        lines.append(f"  added: {', '.join(labels['added'])}")
    if labels["removed"]:
        lines.append(f"  removed: {', '.join(labels['removed'])}")
    for name, (o, n) in labels["changed"].items():
        lines.append(f"  changed: {name} (spec {o} -> {n})")
    return "\n".join(lines)


def _show(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return json.dumps(value) if isinstance(value, (list, dict, str)) else str(value)
