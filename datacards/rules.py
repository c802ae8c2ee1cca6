"""Offline checks of a dataset card's YAML against our rules (no hub needed).

    from datacards.rules import check_card
    problems = check_card(version)            # [] when the card is fine; else one line per problem

Rules: the required keys are present and typed; every config has data_files whose
patterns each match at least one file; every config has dataset_info features, and
they equal the features of the Parquet files they point at.
"""

from __future__ import annotations

from pathlib import Path

import datasets
import pyarrow.parquet as pq

from datacards.card import CARD_FILE, split_front_matter
from schemas.info import DatasetVersion

REQUIRED = {"license": str, "task_categories": list, "tags": list, "size_categories": list, "pretty_name": str,
            "configs": list, "dataset_info": list}
REQUIRED_CONFIGS = ("scores", "scenes")


def check_card(version: DatasetVersion, text: str | None = None) -> list[str]:
    path = version.file(CARD_FILE)
    if text is None:
        if not path.is_file():
            return [f"{path}: no dataset card; run `make card`"]
        text = path.read_text()
    try:
        meta, _ = split_front_matter(text, str(path))
    except Exception as exc:  # yaml errors carry their own line numbers
        return [f"{path}: front matter unreadable: {exc}"]
    problems = []
    for key, kind in REQUIRED.items():
        if key not in meta:
            problems.append(f"missing required key {key!r}")
        elif not isinstance(meta[key], kind) or (kind in (list, str) and not meta[key]):
            problems.append(f"key {key!r} must be a non-empty {kind.__name__}, got {meta[key]!r}")
    if meta.get("license") == "other" and not meta.get("license_name"):
        problems.append("license 'other' needs license_name (e.g. research-only)")
    configs = {c.get("config_name"): c for c in meta.get("configs") or [] if isinstance(c, dict)}
    infos = {i.get("config_name"): i for i in meta.get("dataset_info") or [] if isinstance(i, dict)}
    for name in REQUIRED_CONFIGS:
        if name not in configs:
            problems.append(f"configs: missing config {name!r}")
    for name, config in configs.items():
        problems += _check_config(version.path, name, config, infos.get(name))
    return problems


def _check_config(root: Path, name: str, config: dict, info: dict | None) -> list[str]:
    problems, files = [], []
    entries = config.get("data_files")
    if not isinstance(entries, list) or not entries:
        return [f"config {name!r}: data_files must be a list of {{split, path}}"]
    for entry in entries:
        if not isinstance(entry, dict) or not {"split", "path"} <= set(entry):
            problems.append(f"config {name!r}: data_files entry {entry!r} needs split and path")
            continue
        matched = sorted(root.glob(entry["path"]))
        if not matched:
            problems.append(f"config {name!r}: data_files pattern {entry['path']!r} (split {entry['split']!r}) matches no file")
        files += matched
    if info is None:
        problems.append(f"config {name!r}: no dataset_info entry with its features")
        return problems
    try:
        declared = datasets.Features._from_yaml_list(info.get("features") or [])
    except Exception as exc:
        return problems + [f"config {name!r}: dataset_info features unreadable ({exc})"]
    for path in files:
        if path.suffix != ".parquet":
            continue
        actual = datasets.Features.from_arrow_schema(pq.read_schema(path).remove_metadata())
        if name == "images":  # stored as struct<bytes, path>, declared as Image
            for column in ("face", "depth"):
                if column in actual and isinstance(declared.get(column), datasets.Image):
                    actual[column] = datasets.Image()
        if actual != declared:
            missing = sorted(set(actual) - set(declared))
            extra = sorted(set(declared) - set(actual))
            differ = sorted(k for k in set(actual) & set(declared) if actual[k] != declared[k])
            problems.append(f"config {name!r}: features differ from {path.relative_to(root)}: "
                            f"undeclared {missing}, not in the file {extra}, other type {differ}")
            break
    return problems
