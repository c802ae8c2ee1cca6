"""The interactive pages in headless Chromium: a click on a column header sorts, a filter hides rows and goes into
the URL (and comes back from it), the lost-to view lists the right episodes, the scrubber moves every policy's
frame, marker and score text, and no page loads anything from the network."""

from __future__ import annotations

import json
import re

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.browser import Browser

pytestmark = pytest.mark.slow

COLUMN = """var root = document.getElementById(arguments[0]);
var keys = Array.from(root.querySelectorAll('thead th')).map(th => th.getAttribute('data-key'));
var i = keys.indexOf(arguments[1]);
return Array.from(root.querySelectorAll('tbody tr')).map(tr => tr.children[i].textContent);"""
SCRUBBER = """return Array.from(document.querySelectorAll('.panel')).map(function (panel) {
  var name = panel.getAttribute('data-policy');
  var dot = document.querySelector('circle.marker[data-policy="' + name + '"]');
  var spot = document.querySelector('circle.position[data-policy="' + name + '"]');
  return {name: name, frame: panel.querySelector('img.frame').getAttribute('src'), text: panel.querySelector('p.score').textContent,
          marker: dot.getAttribute('cx') + ',' + dot.getAttribute('cy'), position: spot.getAttribute('cx') + ',' + spot.getAttribute('cy')};
});"""


def numbers(texts: list[str]) -> list[float]:
    return [float("inf") if t == "-" else float(t) for t in texts]


def fragment(browser: Browser) -> str:
    return browser.driver.current_url.partition("#")[2]


def test_a_click_on_a_column_header_sorts_the_version_index_and_a_second_click_reverses_it(built):
    viewer = built[0]
    with Browser() as browser:
        browser.open(viewer)
        scenes = numbers(browser.run(COLUMN, "scenes", "scene"))
        every = pq.read_table(viewer.parent.parent / "scenes.parquet").column("scene_id").to_pylist()
        assert scenes == sorted(every)  # the default order; every scene of the version is a row
        header = browser.driver.find_element("css selector", '#scenes th[data-key="detected"]')
        header.click()
        up = numbers(browser.run(COLUMN, "scenes", "detected"))
        assert up == sorted(up) and "scenes.sort=detected" in fragment(browser)
        header.click()
        down = numbers(browser.run(COLUMN, "scenes", "detected"))
        assert down == sorted(up, reverse=True) and "scenes.sort=-detected" in fragment(browser)
        assert header.get_attribute("aria-sort") == "descending"
        order = browser.run(COLUMN, "scenes", "scene")
        browser.open(viewer, "#" + fragment(browser))  # the URL alone brings the order back
        assert browser.run(COLUMN, "scenes", "scene") == order


def test_a_filter_hides_rows_goes_into_the_url_and_comes_back_from_it(built):
    viewer = built[0]
    table = pq.read_table(viewer.parent.parent / "scenes.parquet")
    splits = table.column("split").to_pylist()
    with Browser() as browser:
        browser.open(viewer)
        split = browser.driver.find_element("css selector", '#scenes select[data-filter="split"]')
        values = [o.get_attribute("value") for o in split.find_elements("css selector", "option")]
        assert values[0] == "" and sorted(values[1:]) == sorted(set(splits))
        wanted = min(set(splits), key=splits.count)  # the rarer split: some rows must go
        browser.run("arguments[0].value = arguments[1]; arguments[0].dispatchEvent(new Event('change'));", split, wanted)
        shown = browser.run(COLUMN, "scenes", "split")
        assert shown == [wanted] * splits.count(wanted) and len(shown) < len(splits)
        assert f"scenes.split={wanted}" in fragment(browser)
        assert browser.driver.find_element("css selector", "#scenes .count").text == f"{len(shown)} of {len(splits)} rows"
        best = sorted(numbers(browser.run(COLUMN, "scenes", "best")))
        low = browser.driver.find_element("css selector", '#scenes input[data-filter="min.best"]')
        bound = best[-1] - 0.1  # the shown values are rounded to 0.1: keep the best of the split
        low.send_keys(f"{bound:.2f}")
        kept = numbers(browser.run(COLUMN, "scenes", "best"))
        assert kept and all(b >= bound for b in kept) and len(kept) <= len(shown) and f"scenes.min.best={bound:.2f}" in fragment(browser)
        link = browser.driver.current_url
        browser.open(viewer)
        assert len(browser.run(COLUMN, "scenes", "split")) == len(splits)  # no fragment: everything
        browser.open(viewer, "#" + link.partition("#")[2])
        assert browser.run(COLUMN, "scenes", "best") == [f"{b:.1f}" for b in kept]
        assert browser.run("return document.querySelector('#scenes select[data-filter=split]').value") == wanted
        browser.driver.find_element("css selector", '#scenes input[data-filter="q"]').send_keys("no such text anywhere")
        assert browser.run(COLUMN, "scenes", "split") == []


def test_the_evaluation_index_sorts_filters_and_lists_where_one_policy_lost_to_another(built):
    eval_media = built[1]
    episodes = pq.read_table(eval_media.parent.parent / "episodes.parquet").to_pandas()
    last = episodes[episodes.step == episodes.step.max()].pivot(index="episode", columns="policy", values="score")
    with Browser() as browser:
        browser.open(eval_media)
        assert len(browser.run(COLUMN, "episodes", "policy")) == last.size  # one row per episode and policy
        policy = browser.driver.find_element("css selector", '#episodes select[data-filter="policy"]')
        browser.run("arguments[0].value = 'oracle'; arguments[0].dispatchEvent(new Event('change'));", policy)
        assert browser.run(COLUMN, "episodes", "policy") == ["oracle"] * len(last) and "episodes.policy=oracle" in fragment(browser)
        browser.driver.find_element("css selector", '#episodes th[data-key="final"]').click()
        finals = numbers(browser.run(COLUMN, "episodes", "final"))
        assert finals == sorted(finals) and np.allclose(sorted(finals), np.sort(100 * last["oracle"].to_numpy()), atol=0.051)
        for a, b in (("stay", "oracle"), ("oracle", "stay")):
            for side, name in (("a", a), ("b", b)):
                pick = browser.driver.find_element("css selector", f'#lost select[data-filter="{side}"]')
                browser.run("arguments[0].value = arguments[1]; arguments[0].dispatchEvent(new Event('change'));", pick, name)
            rows = browser.run("return Array.from(document.querySelectorAll('#lost tbody tr')).map(r => +r.getAttribute('data-row'))")
            expected = sorted(np.flatnonzero(last[a].to_numpy() < last[b].to_numpy()).tolist())
            assert sorted(rows) == expected and f"lost.a={a}" in fragment(browser)
        links = browser.run("return Array.from(document.querySelectorAll('#episodes a')).map(a => a.getAttribute('href'))")
        assert set(links) == {"episode-0000.html"}  # the one episode with media; its rows link to its page


@pytest.mark.parametrize("which", ["episode", "scene"])
def test_the_scrubber_moves_every_policy_s_frame_marker_and_score_text_in_lockstep(built, which):
    eval_media, replay_media = built[1], built[2]
    page = eval_media.parent / "episode-0000.html" if which == "episode" else next(replay_media.parent.glob("scene-*.html"))
    steps = json.loads((page.parent / page.stem / "steps.json").read_text())
    last = steps["steps"] - 1
    assert all((page.parent / p).is_file() for policy in steps["policies"] for key in ("frames", "faces", "depths")
               for p in policy[key] if p)  # every still the page names was written
    moved = [p["name"] for p in steps["policies"] if p["pos"][last] != p["pos"][0]]
    assert moved, "no policy moved: the test needs one that does"
    with Browser() as browser:
        browser.open(page)
        start = {v["name"]: v for v in browser.run(SCRUBBER)}
        assert all(v["text"].startswith("step 0: score ") for v in start.values())
        slider = browser.driver.find_element("css selector", '.scrubber input[type="range"]')
        browser.run("arguments[0].value = arguments[1]; arguments[0].dispatchEvent(new Event('input'));", slider, str(last))
        end = {v["name"]: v for v in browser.run(SCRUBBER)}
        assert browser.run("return document.querySelector('[data-explorer=scrubber]').getAttribute('data-step')") == str(last)
        for name in start:
            assert end[name]["marker"] != start[name]["marker"] and end[name]["text"].startswith(f"step {last}: score ")
        for name in moved:
            assert end[name]["frame"] != start[name]["frame"] and end[name]["position"] != start[name]["position"]
        for policy in steps["policies"]:
            assert f"{100 * policy['score'][last]:.1f} %" in end[policy["name"]]["text"]
        body = browser.driver.find_element("css selector", "body")
        body.send_keys("\ue012")  # the left arrow key
        assert browser.run("return document.querySelector('[data-explorer=scrubber]').getAttribute('data-step')") == str(last - 1)
        assert all(v["text"].startswith(f"step {last - 1}:") for v in browser.run(SCRUBBER))
        if which == "scene":  # replay: the map is the recorded score grid
            assert browser.run("return document.querySelector('svg.landscape image').getAttribute('href')").endswith("landscape.png")


LOADS = re.compile(r"""(?:src|href)\s*=\s*["']([^"']+)|url\(\s*["']?([^"')]+)|@import\s+["']([^"']+)|\b(fetch|XMLHttpRequest|WebSocket|EventSource)\b""")


def test_no_page_loads_anything_from_the_network(built):
    sites = [p.parent for p in built]
    files = [f for site in sites for f in site.rglob("*") if f.suffix in (".html", ".js", ".css")]
    assert any(f.name == "explorer.js" for f in files)
    remote = [(f.name, "".join(m)) for f in files for m in LOADS.findall(f.read_text())
              if m[3] or "://" in "".join(m[:3]) or "".join(m[:3]).startswith("//")]
    assert remote == []
    with Browser() as browser:  # and every request Chromium itself sent for each page
        for page in [p for site in sites for p in site.glob("*.html")]:
            browser.requests()
            browser.driver.get(page.resolve().as_uri())  # returns once the page has loaded
            urls = browser.requests()
            assert page.resolve().as_uri() in urls and all(u.startswith(("file://", "data:", "about:")) for u in urls), (page, urls)
            if "explorer.js" in page.read_text():
                assert any(u.endswith("/assets/explorer.js") for u in urls), (page, urls)
