"""One source for every file and member name: `schemas/` spells them, every other module imports them.

A string literal that is exactly a table file, a layout folder or a sample member name
(`"labels.parquet"`, `"face.jpg"`, `"scores/…"`) outside `schemas/` is a second spelling
that can drift from the first; this test names each one it finds.
"""

from __future__ import annotations

import ast
from pathlib import Path

from schemas import info, samples

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("pipelines", "labelers", "datacards", "training")
NAMES = {info.INFO_FILE, info.IN_PROGRESS_FILE, info.SCENES_FILE, info.LABELS_FILE, info.CARD_FILE,
         samples.FACE, samples.DEPTH}
PREFIXES = (info.SCORES_DIR + "/", info.SHARDS_DIR + "/", info.IMAGES_DIR + "/")


def spellings(path: Path, root: Path = REPO) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            text = node.value
            if text in NAMES or (text.startswith(PREFIXES) and " " not in text):  # a path, not a sentence about one
                found.append(f"{path.relative_to(root)}:{node.lineno}: {text!r}")
    return found


def test_table_and_member_names_are_spelled_only_in_schemas():
    found = [hit for package in PACKAGES for path in sorted((REPO / package).rglob("*.py")) for hit in spellings(path)]
    assert found == [], "import these names from schemas/ instead:\n" + "\n".join(found)


def test_the_check_sees_a_second_spelling(tmp_path):
    bad = tmp_path / "training" / "probe_names.py"  # a module of a package, written under tmp only
    bad.parent.mkdir()
    bad.write_text('LABELS = "labels.parquet"\nSHARD = "shards/train-000000.tar"\n')
    assert spellings(bad, tmp_path) == ["training/probe_names.py:1: 'labels.parquet'", "training/probe_names.py:2: 'shards/train-000000.tar'"]
