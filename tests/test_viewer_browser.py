"""The viewer and the media pages, opened in headless Chromium: nothing broken, nothing blank."""

from __future__ import annotations

import shutil

import pytest

from tests.browser import Browser, local_links

pytestmark = pytest.mark.slow


def test_every_page_loads_whole_in_chromium(built):
    viewer, eval_media, replay_media = built
    pages = [*sorted(viewer.parent.glob("*.html")), *sorted(eval_media.parent.glob("*.html")), *sorted(replay_media.parent.glob("*.html"))]
    episode, scene = eval_media.parent / "episode-0000.html", next(replay_media.parent.glob("scene-*.html"))
    assert len(pages) == 4 + 2 + 2 and episode in pages  # smoke: index + 3 scenes; each media index + its one page
    with Browser() as browser:
        reports = [browser.check(page) for page in pages]
    for report in reports:
        assert report.problems == [], report
        assert local_links(report.page) == [], report.page
    by_page = {r.page: r for r in reports}
    assert by_page[episode].videos == 3 and by_page[episode].images == 1 + 3 + 3 * 3  # side by side, 3 strips; scrubber: 3 x frame, face, depth
    # walks, side by side, the strips; the scrubber's frame and crops of each policy (crops hidden where its start shows no face)
    assert by_page[scene].videos >= 5 and 2 + 2 * by_page[scene].videos <= by_page[scene].images <= 2 + 4 * by_page[scene].videos
    assert by_page[replay_media].images == 1  # the walks, as a thumbnail
    assert all(by_page[p].images == 3 for p in viewer.parent.glob("scene-*.html"))  # grid, faces, depth


def test_the_browser_check_catches_a_missing_image_and_a_broken_video(built, tmp_path):
    viewer, eval_media, _ = built
    broken = tmp_path / "media"
    shutil.copytree(eval_media.parent, broken)
    first = sorted(broken.glob("episode-*/*.png"))[0]
    first.unlink()
    video = sorted(broken.glob("episode-*/*.mp4"))[0]
    video.write_bytes(video.read_bytes()[:200])  # a truncated file: no duration
    with Browser() as browser:
        report = browser.check(broken / "episode-0000.html")
    assert any("did not load" in p for p in report.problems)
    assert any(p.startswith("video") for p in report.problems)
    assert any(p.startswith("console") for p in report.problems)
    assert first.name in " ".join(local_links(broken / "episode-0000.html"))


def test_the_card_links_the_viewer_and_results_link_the_media(built):
    viewer, eval_media, replay_media = built
    card = (viewer.parent.parent / "README.md").read_text()
    assert "(viewer/index.html)" in card
    assert "(media/index.html)" in (eval_media.parent.parent / "results.md").read_text()
    assert "(media/index.html)" in (replay_media.parent.parent / "results.md").read_text()
