"""Pages opened in a real browser: Debian's headless Chromium, driven by Selenium (make setup installs both).

    with Browser() as browser:
        report = browser.check(Path("viewer/index.html"), screenshot=Path("/tmp/shot.png"))
        assert report.problems == []

A page passes when every <img> shown loaded (natural size > 0), every <video> knows its duration (> 0, so
it decoded), the console logged no error (a missing file is one) and its screenshot is not blank.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
SHOWN = "Array.from(document.images).filter(i => i.getClientRects().length > 0)"  # a hidden <img> (a scrubber's lost face) is not checked
READY = """return """ + SHOWN + """.every(i => i.complete) &&
  Array.from(document.querySelectorAll('video')).every(v => v.readyState >= 1 || v.error);"""
MEDIA = """return {images: """ + SHOWN + """.map(i => [i.getAttribute('src'), i.naturalWidth, i.naturalHeight]),
  videos: Array.from(document.querySelectorAll('video')).map(v => [v.getAttribute('src'), v.duration, v.videoWidth,
                                                              v.error ? v.error.code : 0])};"""


@dataclass
class PageReport:
    page: Path
    images: int = 0
    videos: int = 0
    problems: list[str] = field(default_factory=list)


class Browser:
    def __init__(self, width: int = 1280, height: int = 900):
        missing = [p for p in (CHROMIUM, DRIVER) if not shutil.which(p)]
        if missing:
            raise RuntimeError(f"{missing} not found: install Debian's chromium and chromium-driver (make setup does)")
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        options = webdriver.ChromeOptions()
        for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", f"--window-size={width},{height}",
                     "--allow-file-access-from-files", "--autoplay-policy=no-user-gesture-required"):
            options.add_argument(flag)
        options.binary_location = CHROMIUM
        options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})  # performance: the DevTools network events
        self.driver = webdriver.Chrome(service=Service(DRIVER), options=options)

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.driver.quit()

    def open(self, page: Path, fragment: str = "", timeout: float = 30.0) -> None:
        """Load `page` (with a URL fragment: "#split=val") and wait until core/web/explorer.js has built its controls."""
        self.driver.get("about:blank")  # a new load even when only the fragment differs from the page open now
        self.driver.get(page.resolve().as_uri() + fragment)
        deadline = time.monotonic() + timeout
        while not self.driver.execute_script("return document.documentElement.getAttribute('data-explorer-ready') === '1'"):
            if time.monotonic() > deadline:
                raise AssertionError(f"{page}: the explorer script did not run within {timeout} s")
            time.sleep(0.05)

    def requests(self) -> list[str]:
        """The URL of every request the browser sent since the last call (DevTools' Network.requestWillBeSent)."""
        import json

        events = (json.loads(entry["message"])["message"] for entry in self.driver.get_log("performance"))
        return [e["params"]["request"]["url"] for e in events if e.get("method") == "Network.requestWillBeSent"]

    def run(self, script: str, *args):
        return self.driver.execute_script(script, *args)

    def check(self, page: Path, screenshot: Path | None = None, timeout: float = 30.0) -> PageReport:
        driver = self.driver
        driver.get(page.resolve().as_uri())
        deadline = time.monotonic() + timeout
        while not driver.execute_script(READY) and time.monotonic() < deadline:
            time.sleep(0.1)
        media = driver.execute_script(MEDIA)
        report = PageReport(page, len(media["images"]), len(media["videos"]))
        report.problems += [f"image {src} did not load" for src, w, h in media["images"] if not (w > 0 and h > 0)]
        report.problems += [f"video {src}: duration {d}, width {w}, error {e}" for src, d, w, e in media["videos"]
                            if e or not (d and d > 0 and w > 0)]
        report.problems += [f"console: {entry['message']}" for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
        path = screenshot or page.with_suffix(".check.png")
        driver.save_screenshot(str(path))
        pixels = _read_png(path)
        if pixels.std() < 5:
            report.problems.append(f"the screenshot {path} is blank (pixel std {pixels.std():.1f})")
        if screenshot is None:
            path.unlink()
        return report


def _read_png(path: Path) -> np.ndarray:
    import cv2

    image = cv2.imread(str(path))
    if image is None:
        raise RuntimeError(f"{path}: the browser's screenshot is unreadable")
    return image.astype(np.float32)


def local_links(page: Path) -> list[str]:
    """Relative href/src targets of a page that do not exist on disk."""
    import re

    text = page.read_text()
    targets = re.findall(r'(?:href|src)="([^"#]+)"', text)
    return [t for t in targets if "://" not in t and not (page.parent / t).exists()]
