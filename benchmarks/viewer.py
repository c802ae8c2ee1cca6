"""Issue 44's viewer bars: a version's interactive viewer builds in <= 60 s on 2 cores, and its index (a row per
scene) opens and sorts in under 1 s in headless Chromium, timed by the browser itself.

    python -m benchmarks.viewer --data /data/policy/latest      # the 750-scene policy version

The viewer is built into a scratch mirror of the version (symlinks to its files), so the version is not touched.
Open: navigation start to the moment core/web/explorer.js has built every table (performance.now()); the load
event too. Sort: a click on a column header until the next frame has been painted (requestAnimationFrame, then
a task). Medians of --rounds fresh loads. Writes benchmarks/results/viewer.json.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.results import RESULTS, write_result

SORT = """var done = arguments[arguments.length - 1], th = document.querySelector('#scenes th[data-key="' + arguments[0] + '"]');
var start = performance.now();
th.click();
requestAnimationFrame(function () { setTimeout(function () { done(performance.now() - start); }, 0); });"""


def get_args_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default="data/default/latest", help="dataset version folder")
    p.add_argument("--rounds", type=int, default=5, help="fresh page loads (and sorts) timed")
    p.add_argument("--out", type=Path, default=RESULTS / "viewer.json")
    return p


def main(argv=None) -> int:
    from datacards.viewer import write_viewer
    from schemas.info import open_version
    from tests.browser import Browser

    args = get_args_parser().parse_args(argv)
    source = Path(args.data).resolve()
    with tempfile.TemporaryDirectory(prefix="viewer-bench-") as scratch:
        mirror = Path(scratch) / source.name
        mirror.mkdir()
        for item in source.iterdir():
            if item.name != "viewer":
                (mirror / item.name).symlink_to(item)
        version = open_version(mirror)
        start = time.perf_counter()
        index = write_viewer(version)
        build = time.perf_counter() - start
        opened, loaded, sorted_ms, rows = [], [], [], 0
        with Browser() as browser:
            for _ in range(args.rounds):
                browser.open(index)
                opened.append(float(browser.run("return document.documentElement.getAttribute('data-explorer-ms')")))
                loaded.append(browser.run("var t = performance.getEntriesByType('navigation')[0]; return t.loadEventEnd - t.startTime;"))
                rows = browser.run("return document.querySelectorAll('#scenes tbody tr').length")
                sorted_ms.append(browser.driver.execute_async_script(SORT, "best"))
        size = index.stat().st_size
    result = {"data": str(source), "dataset": version.info.version, "scenes": version.info.counts.scenes, "rows_shown": rows,
              "index_bytes": size, "build_seconds": round(build, 1), "rounds": args.rounds,
              "open_ms": round(statistics.median(opened), 1), "load_event_ms": round(statistics.median(loaded), 1),
              "sort_ms": round(statistics.median(sorted_ms), 1),
              "open_plus_sort_ms": round(statistics.median(opened) + statistics.median(sorted_ms), 1), "open_ms_all": opened, "sort_ms_all": [round(x, 1) for x in sorted_ms],
              "bars": {"build_seconds": 60, "open_and_sort_ms": 1000}}
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
