"""Markdown sections of the dataset card, each generated from info.json or schemas/.

    from datacards.sections import schema_section
    markdown = schema_section(version)
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pyarrow.parquet as pq

from pipelines.quality import format_report
from schemas.info import LABELS_FILE, DatasetInfo, DatasetVersion
from schemas.tables import LABEL_CLASSES, LABEL_KEYS, SCENES, SCORES, TableSpec, label_spec_table


def _table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def render_path(config: dict) -> str:
    """How each cell was rendered: the face window (with its sizes) or the full frame."""
    camera, face = config["camera"], config["face"]
    if camera.get("window", "full") == "full":
        return f"full frame; detection in a window {face['roi_scale']} face heights wide"
    path = (f"face window: {camera['window_scale']} projected face heights wide, off-centre frustum of the same camera; "
            f"detection in {face['roi_scale']} face heights")
    extras = [text for on, text in ((camera.get("cull"), "culled human"),
                                    (face.get("pyramid") == "geometry", "the detector's pyramid levels that can hold the face"),
                                    (face.get("occlusion") == "depth", "occlusion from one pass against the colour depth")) if on]
    return path + (f"; {', '.join(extras)}" if extras else "")


def scenario_row(info: DatasetInfo) -> str:
    """The scenario pack: its name and the hash of the copy the version holds (versions from 1.1), else what the config names."""
    named = info.config["scene"]["scenario"]
    if info.scenario is None:
        return named
    record = info.scenario
    return record.name + (f" (from `{named}`)" if named != record.name else "") + f", pack `{record.hash}` recorded in info.json"


def made_table(info: DatasetInfo) -> str:
    face = info.face_backend
    rows = [
        ("version", f"`{info.version}` (codebase {info.codebase_version})"),
        ("created", info.created_at),
        ("code version", f"`{info.code_version}`"),
        ("scenario", scenario_row(info)),
        ("data version", f"{info.config['dataset']['version']} (pipelines/versions.py)"),
        ("grid", f"{info.grid.cols}x{info.grid.rows}, {info.grid.spacing} m spacing, {info.grid.distance} m, aim {info.grid.aim}"),
        ("camera", f"{info.config['camera']['width']}x{info.config['camera']['height']}, vertical FOV {info.config['camera']['fovy']}°, near {info.config['camera']['near']} m"),
        ("render path", render_path(info.config)),
        ("face backend", f"{face.detector} (upsample {face.upsample}), {face.alignment}, {face.embedding}, dlib {face.dlib_version}"),
        ("score", "exp(−L2 distance to the nearest gallery embedding); gallery: 5 unoccluded views per human"),
    ]
    rows += [(f"model sha256 ({name})", f"`{digest}`") for name, digest in sorted(face.models.items())]
    rows += [("dataset seed", info.seed), ("scene seeds", "per scene, in `scenes.seed` (derived from the dataset seed)")]
    return "\n".join(f"| {k} | {v} |" for k, v in rows)


def assets_section(info: DatasetInfo) -> str:
    humans, objects = info.assets.humans, info.assets.objects
    parts = [
        f"**Humans**: {humans.count} {'generated identities (anny)' if humans.source == 'anny' else 'MakeHuman characters'} "
        f"(sha256 `{humans.hash[:16]}…`). Licence: {humans.license}."
        + (f" Left out (a gallery view without a detection): {humans.skipped}." if humans.skipped else ""),
        "",
        f"**Occluders**: {objects.count} objects (pool sha256 `{objects.hash[:16]}…`), "
        "meshes extracted from registry wheels plus procedural shapes, each rescaled to a plausible size.",
        "",
    ]
    items = objects.items or _catalog_items(objects.path)
    by_source = Counter(item["source"] for item in items)
    rows = []
    for package, meta in sorted(objects.sources.items()):
        count = sum(n for s, n in by_source.items() if s.startswith(f"{package}=="))
        rows.append([f"{package}=={meta['version']}", meta["license"], count or "-", f"`{meta.get('wheel_sha256', '')[:16]}…`"])
    if by_source.get("procedural"):
        licence = next(i["license"] for i in items if i["source"] == "procedural")
        rows.append(["procedural (activeface)", licence, by_source["procedural"], "-"])
    parts.append(_table(["source", "licence", "objects", "wheel sha256"], rows))
    return "\n".join(parts)


def _catalog_items(path: str | None) -> list[dict]:
    """Per-object provenance from the pool catalog, for versions made before info.json held it."""
    catalog = Path(path or "") / "catalog.json"
    try:
        return json.loads(catalog.read_text())["objects"]
    except (OSError, ValueError, KeyError):
        return []


def splits_section(info: DatasetInfo) -> str:
    s = info.splits
    disjoint = ", ".join(f"{k.replace('_', ' ')}: {'yes' if v else 'NO'}" for k, v in s.disjoint.items())
    dup = s.duplicates
    lines = [
        _table(["pool", "humans", "objects"], [[p, ", ".join(map(str, s.humans[p])), len(s.objects[p])] for p in ("train", "val")]),
        "",
        f"Disjointness checked: {disjoint}. `test` scenes draw from the held-out (val) pools.",
        "",
        f"Near-duplicate identities (kept in one split, a confusion inside a group counts as correct): "
        f"{dup.get('groups', [])}; measured mean same-view distances {dup.get('group_distances', {})}; "
        f"closest different identities {dup.get('min_between_identities')}, mean {dup.get('mean_between_identities')}.",
    ]
    return "\n".join(lines)


def _spec_table(spec: TableSpec, title: str) -> str:
    rows = [[f"`{c.name}`", f"`{c.type}`", "yes" if c.nullable else "no", c.doc] for c in spec.columns]
    return f"**{title}**\n\n" + _table(["column", "type", "nullable", "meaning"], rows)


def schema_section(version: DatasetVersion) -> str:
    parts = [_spec_table(SCENES, "scenes.parquet — one row per scene"),
             _spec_table(SCORES, "scores/<split>-NNNNN.parquet — one row per grid cell (detected or not)")]
    if version.file(LABELS_FILE).exists():
        methods = [n for n in pq.read_schema(version.file(LABELS_FILE)).names if n not in LABEL_KEYS]
        parts.append(_spec_table(label_spec_table(methods), "labels.parquet — one row per labelled cell")
                     + f"\n\nClass order on both axes: {list(LABEL_CLASSES)} = [left, none, right] / [down, none, up].")
    parts.append("**shards/<split>-NNNNNN.tar** — WebDataset, one sample per detected cell, key "
                 "`s{scene_id:06d}_y{gy:02d}_x{gx:02d}`: `face.jpg` (detector crop with margin, 160x128), "
                 "`depth.png` (16-bit, millimetres, same crop), `json` (the score row).")
    return "\n\n".join(parts)


def statistics_section(version: DatasetVersion) -> str:
    info = version.info
    quality = info.quality
    rows = []
    for split, q in quality.splits.items():
        rows.append([split, q.cells, q.detected, f"{100 * q.detection_rate:.1f} %" if q.detection_rate is not None else "-",
                     _fmt(q.mean_score_unoccluded), _fmt(q.mean_score_occluded),
                     _fmt(q.spearman_score_occlusion), _fmt(q.rank1_unoccluded, pct=True)])
    parts = [_table(["split", "cells", "detected", "detection rate", "mean score (occ. < 5 %)", "mean score (occ. ≥ 5 %)",
                     "Spearman(score, occlusion)", "rank-1 (occ. < 5 %)"], rows)]
    parts.append("Scenes per split: " + ", ".join(f"{k} {v}" for k, v in info.counts.scenes_by_split.items()) + ".")
    by_occ = quality.overall.detection_by_occlusion
    parts.append("Detection rate by occlusion: " + ", ".join(f"{k}: {_fmt(v, pct=True)}" for k, v in by_occ.items()) + ".")
    parts.append("Realism report (as printed by the sweep):\n\n```\n" + format_report(quality.to_dict()) + "\n```")
    if info.labels:
        rows = []
        for name, entry in info.labels.items():
            for split, axes in entry.class_balance.items():
                for axis, fractions in axes.items():
                    rows.append([name, f"`{entry.hash}`", split, axis] + [_fmt(fractions[c], pct=True) for c in LABEL_CLASSES])
        parts.append("Label class balance (soft labels: the larger outer probability; ties and [0, 1, 0] count as none):\n\n"
                     + _table(["method", "spec hash", "split", "axis"] + list(LABEL_CLASSES), rows))
        specs = {n: e.spec for n, e in info.labels.items()}
        parts.append("Label specs:\n\n```json\n" + json.dumps(specs, indent=1, sort_keys=True) + "\n```")
    else:
        parts.append("No labels yet (`make labels METHOD=all`).")
    return "\n\n".join(parts)


def _fmt(value, pct: bool = False) -> str:
    if value is None:
        return "-"
    return f"{100 * value:.1f} %" if pct else f"{value:.3f}"
