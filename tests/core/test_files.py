"""core.files: atomic writes, sha256, strict JSON."""

from __future__ import annotations

import pytest

from core.files import atomic_path, sha256_file, strict_json, write_text_atomic


def test_a_failed_atomic_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "info.json"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["info.json"]
    with atomic_path(target, suffix=".npy") as tmp:
        assert tmp.name.startswith(".info.json.tmp-") and tmp.suffix == ".npy"
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert sha256_file(target) == "11507a0e2f5e69d5dfa40a62a1bd7b6ee57e6bcd85c67c9b8431b36fff21c437"


def test_strict_json_refuses_duplicates_and_nan():
    assert strict_json('{"a": 1}') == {"a": 1}
    with pytest.raises(ValueError, match="duplicate key 'a'"):
        strict_json('{"a": 1, "a": 2}')
    with pytest.raises(ValueError, match="NaN"):
        strict_json('{"a": NaN}')
