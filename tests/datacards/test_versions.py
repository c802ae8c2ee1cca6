"""list_versions / diff_versions on hand-made version folders (no sweep needed)."""

import json

import pytest

from datacards.verify import VerifyReport, write_stamp
from datacards.versions import diff_versions, flatten, format_diff, format_versions, list_versions
from schemas.info import CODEBASE_VERSION, IN_PROGRESS_FILE, INFO_FILE, CountsInfo, DatasetError, DatasetInfo, GridInfo, LabelInfo
from tests.schemas.test_info import ASSETS, FACE, SPLITS, quality

CONFIG = {"dataset": {"name": "t", "seed": 3, "version": "1.0.0"}, "grid": {"cols": 20, "rows": 20, "spacing": 0.02},
          "scene": {"scenario": "indoor"}, "splits": {"train_scenes": 12, "val_scenes": 4, "test_scenes": 0}}


def make_info(version, config=CONFIG, detection_rate=0.5, labels=None, created_at="2026-01-01T00:00:00+00:00"):
    return DatasetInfo(codebase_version=CODEBASE_VERSION, name="t", version=version, config=config, seed=3, assets=ASSETS,
                       face_backend=FACE, grid=GridInfo(cols=config["grid"]["cols"], rows=config["grid"]["rows"], spacing=0.02, distance=2.0,
                                                     aim="straight", axes="", offset_h=[], offset_v=[]), splits=SPLITS,
                       counts=CountsInfo(scenes=16, cells=6400, detected=int(6400 * detection_rate), shards=1),
                       quality=quality(detection_rate), files=[],
                       created_at=created_at, code_version="x", labels=labels or {})


def label(spec_hash):
    return LabelInfo(spec={}, hash=spec_hash, scores_hash="s", rows=0, class_balance={})


def write_version(root, version, **changes):
    path = root / "t" / version
    path.mkdir(parents=True)
    (path / INFO_FILE).write_text(make_info(version, **changes).to_json())
    return path


@pytest.fixture
def root(tmp_path):
    a = write_version(tmp_path, "v1.0.0-aaaaaaaa", labels={"ds": label("h1"), "ir": label("h2")})
    config = json.loads(json.dumps(CONFIG))
    config["grid"]["cols"] = 24
    b = write_version(tmp_path, "v1.0.0-bbbbbbbb", config=config, detection_rate=0.625, created_at="2026-02-01T00:00:00+00:00",
                      labels={"ds": label("h9"), "ec": label("h3")})
    (b / "README.md").write_text("# card\n")
    write_stamp(a, VerifyReport(path=a))
    (tmp_path / "t" / "latest").symlink_to(b.name)
    running = tmp_path / "t" / "v1.0.0-cccccccc"
    running.mkdir()
    (running / IN_PROGRESS_FILE).write_text(json.dumps({"config": CONFIG, "started_at": "2026-03-01T00:00:00+00:00"}))
    return tmp_path


def test_list_versions_summarises_finished_and_running_versions(root):
    rows = list_versions(root, "t")
    assert [r["id"] for r in rows] == ["v1.0.0-aaaaaaaa", "v1.0.0-bbbbbbbb", "v1.0.0-cccccccc"]
    a, b, running = rows
    assert a["scenes"] == {"train": 12, "val": 4, "test": 0} and a["grid"] == "20x20" and b["grid"] == "24x20"
    assert a["seed"] == 3 and a["scenario"] == "indoor" and a["cells"] == 6400 and b["detected"] == 4000
    assert (a["card"], b["card"]) == (False, True) and b["latest"] and not a["latest"]
    assert a["verified"].startswith("yes (") and b["verified"] == "never"
    assert running["status"] == "in progress" and running["cells"] is None and running["grid"] == "20x20"
    assert list_versions(root, None) == rows


def test_format_versions_is_an_aligned_table(root):
    text = format_versions(list_versions(root, "t"))
    lines = text.splitlines()
    assert len(lines) == 4 and lines[0].startswith("name")
    assert "v1.0.0-bbbbbbbb (latest)" in text and "in progress" in lines[3] and "12/4/0" in lines[1]
    column = lines[0].index("verified")
    assert lines[1][column:].startswith("yes (") and lines[2][column:].startswith("never")
    assert format_versions([]) == "no dataset versions found"


def test_diff_names_changed_config_counts_quality_and_labels(root):
    d = diff_versions(root / "t" / "v1.0.0-aaaaaaaa", root / "t" / "latest")
    assert d["config"] == {"grid.cols": (20, 24)}
    assert d["counts"] == {"detected": (3200, 4000)}
    assert d["quality"]["detection_rate"] == (0.5, 0.625) and d["quality"]["rank1_unoccluded"] == (1.0, 1.0)
    assert d["labels"] == {"added": ["ec"], "removed": ["ir"], "changed": {"ds": ("h1", "h9")}}
    text = format_diff(d)
    assert "t/v1.0.0-aaaaaaaa -> t/v1.0.0-bbbbbbbb" in text
    assert "  grid.cols: 20 -> 24" in text
    assert "  detection_rate: 0.5 -> 0.625 (+0.125)" in text
    assert "  rank1_unoccluded: 1 -> 1  (same)" in text
    assert "added: ec" in text and "removed: ir" in text and "changed: ds (spec h1 -> h9)" in text


def test_diff_refuses_an_unfinished_version(root):
    with pytest.raises(DatasetError, match="not finished"):
        diff_versions(root / "t" / "v1.0.0-aaaaaaaa", root / "t" / "v1.0.0-cccccccc")


def test_flatten_uses_dotted_keys_and_keeps_lists():
    assert flatten({"a": {"b": 1, "c": {"d": [1, 2]}}, "e": {}}) == {"a.b": 1, "a.c.d": [1, 2], "e": {}}
