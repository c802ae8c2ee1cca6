"""The version viewer that `make card` writes: a page per scene, verified like the figures, replaced whole."""

from __future__ import annotations

import json
import re
import shutil

import pytest

from datacards import viewer
from datacards.card import write_card
from datacards.cli import main as card_main
from datacards.verify import verify_version
from schemas.info import open_version


@pytest.fixture
def labelled_copy(smoke_labelled, tmp_path):
    copy = tmp_path / smoke_labelled.name
    shutil.copytree(smoke_labelled, copy)
    return copy


def test_the_card_writes_a_page_per_scene_links_it_and_still_verifies(labelled_copy):
    write_card(open_version(labelled_copy))
    pages = sorted(p.name for p in (labelled_copy / "viewer").glob("*.html"))
    assert pages == ["index.html", "scene-000000.html", "scene-000001.html", "scene-000002.html"]
    index = (labelled_copy / "viewer" / "index.html").read_text()
    table = json.loads(re.search(r'<div data-explorer="table" id="scenes"><script type="application/json">(.*?)</script>', index).group(1))
    assert [r[0] for r in table["rows"]] == [0, 1, 2] and table["links"]["scene"] == pages[1:]  # every scene a row, linked to its page
    assert {c["key"]: c["filter"] for c in table["columns"]}["split"] == "select" and 'href="../README.md"' in index
    assert 'src="assets/explorer.js"' in index and (labelled_copy / "viewer" / "assets" / "explorer.css").is_file()
    scene = (labelled_copy / "viewer" / "scene-000002.html").read_text()
    assert all(f'src="scene-000002-{part}"' in scene for part in ("grid.png", "faces.jpg", "depth.jpg"))
    assert "(viewer/index.html)" in (labelled_copy / "README.md").read_text()
    report = verify_version(labelled_copy)
    assert report.problems == []


def test_scenes_per_split_bound_the_pages_and_a_rebuild_leaves_no_stale_page(labelled_copy):
    version = open_version(labelled_copy)
    viewer.write_viewer(version)
    viewer.write_viewer(version, scenes_per_split=1)  # smoke: 2 train scenes, 1 val
    assert sorted(p.name for p in (labelled_copy / "viewer").glob("scene-*.html")) == ["scene-000000.html", "scene-000002.html"]


def test_a_failed_build_keeps_the_old_viewer_and_leaves_no_scratch(labelled_copy, monkeypatch):
    version = open_version(labelled_copy)
    viewer.write_viewer(version)
    before = {p.relative_to(labelled_copy): p.read_bytes() for p in (labelled_copy / "viewer").rglob("*") if p.is_file()}

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(viewer, "mosaics", broken)
    with pytest.raises(OSError):
        viewer.write_viewer(version)
    assert {p.relative_to(labelled_copy): p.read_bytes() for p in (labelled_copy / "viewer").rglob("*") if p.is_file()} == before
    assert not (labelled_copy / ".viewer.tmp").exists()


def test_viewer_scenes_out_of_range_is_one_clear_error(labelled_copy, capsys):
    assert card_main(["card", "--data", str(labelled_copy), "--viewer-scenes", "-1"]) == 2
    assert "--viewer-scenes -1 is out of range" in capsys.readouterr().err
    assert not (labelled_copy / "viewer").exists()
