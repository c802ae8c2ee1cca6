"""The interactive parts of the static pages: sortable, filterable tables and a step scrubber, run by one
script and one stylesheet that are copied next to the pages (no server, no network, no CDN).

    from core.explorer import data_table, scrubber, write_assets, HEAD
    write_assets(site)                                   # site/assets/explorer.js + explorer.css
    body = data_table("scenes", columns, rows, links={"scene": hrefs}, sort="scene")
    write_page(site / "index.html", "scenes", body, head=HEAD)

Each element carries its data as JSON; explorer.js builds the controls and keeps their state in the
URL's fragment (index.html#split=val&sort=-best), so a filtered view can be shared as a link.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

from core.html import Markup, esc

WEB = Path(__file__).with_name("web")
ASSETS_DIR = "assets"
ASSET_FILES = ("explorer.js", "explorer.css")


def head(prefix: str = "") -> str:
    """The <head> lines a page with explorer elements needs; `prefix`: the way from the page to the site's root."""
    return (f'<link rel="stylesheet" href="{esc(prefix + ASSETS_DIR)}/explorer.css">'
            f'<script defer src="{esc(prefix + ASSETS_DIR)}/explorer.js"></script>')


HEAD = head()


def write_assets(site: Path) -> Path:
    """Copy the script and the stylesheet into site/assets/ (replacing older copies)."""
    folder = Path(site) / ASSETS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    for name in ASSET_FILES:
        shutil.copyfile(WEB / name, folder / name)
    return folder


@dataclass(frozen=True)
class Column:
    key: str
    label: str
    type: str = "text"  # text | number
    filter: str = ""  # "" | select | range
    digits: int | None = None  # numbers: decimals shown

    def spec(self) -> dict:
        out = {"key": self.key, "label": self.label, "type": self.type, "filter": self.filter}
        return out if self.digits is None else {**out, "digits": self.digits}


def move_words(move: tuple[int, int] | None) -> str:
    """(dh, dv) in grid steps as words: "right", "left+up", "stay"; None (no move: the last step) is "end"."""
    if move is None:
        return "end"
    dh, dv = move
    words = [w for w, on in (("right", dh > 0), ("left", dh < 0), ("up", dv > 0), ("down", dv < 0)) if on]
    return "+".join(words) or "stay"


def _clean(value):
    """JSON without NaN: a missing number is null (shown as -, sorted last)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item"):  # numpy scalars
        return _clean(value.item())
    return value


def element(kind: str, data: dict, element_id: str = "") -> Markup:
    """<div data-explorer=kind> holding `data` as JSON (safe inside a <script>: no "</" survives)."""
    text = json.dumps(_clean(data), separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    ident = f' id="{esc(element_id)}"' if element_id else ""
    return Markup(f'<div data-explorer="{kind}"{ident}><script type="application/json">{text}</script></div>')


def data_table(element_id: str, columns: list[Column], rows: list[list], links: dict[str, list[str | None]] | None = None,
               sort: str = "") -> Markup:
    """A table sortable by any column (click its header) and filterable by text, by the `select` columns'
    values and the `range` columns' bounds. `links`: {column key: href per row (None: plain text)}."""
    width = len(columns)
    bad = [i for i, row in enumerate(rows) if len(row) != width]
    if bad:
        raise ValueError(f"table {element_id}: row {bad[0]} has {len(rows[bad[0]])} cells for {width} columns")
    for key, hrefs in (links or {}).items():
        if len(hrefs) != len(rows):
            raise ValueError(f"table {element_id}: {len(hrefs)} links in column {key} for {len(rows)} rows")
    return element("table", {"columns": [c.spec() for c in columns], "rows": rows, "links": links or {}, "sort": sort}, element_id)


def scrubber(policies: list[dict], steps: int, landscape: dict | None = None, axes: tuple[str, str] | None = None) -> Markup:
    """One slider (and ←/→) stepping every policy in lockstep. Per policy: name, frames, faces, depths (an image
    path per step, None where there is none), score (0-1) and detected per step, moves (words, "" at the end) and
    pos ((x, y) per step: the grid cell on `landscape` {image, cols, rows}, or any plane coordinates without one)."""
    keys = ("frames", "faces", "depths", "score", "detected", "moves", "pos")
    for policy in policies:
        short = [k for k in keys if len(policy[k]) != len(policy["score"])]
        if short:
            raise ValueError(f"scrubber: policy {policy['name']}: {short} differ in length from its {len(policy['score'])} steps")
    return element("scrubber", {"steps": steps, "policies": policies, "landscape": landscape, "axes": list(axes) if axes else None})


def lost_view(policies: list[str], episodes: list[int], finals: dict[str, list[float]], links: list[str | None], a: str, b: str) -> Markup:
    """Two pickers (A, B) and the episodes where A's final score ended below B's, worst first."""
    return element("lost", {"policies": policies, "episodes": episodes, "finals": finals, "links": links, "a": a, "b": b}, "lost")
