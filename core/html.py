"""Static HTML pages that open from the file system: no server, no script from a network, relative links only.

    from core.html import page, figure, video, link, table, write_page
    body = figure("walks.png", "walks of every policy") + video("model.mp4", "the model's episode")
    write_page(Path("viewer/scene-0001.html"), "scene 1", body, up="index.html")
"""

from __future__ import annotations

import html
import os
from pathlib import Path

from core.files import write_text_atomic

STYLE = """body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1200px;padding:0 1em;color:#222}
h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.6em}table{border-collapse:collapse;font-size:.9em}
td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left}th{background:#f2f2f2}
figure{display:inline-block;margin:.5em 1em .5em 0;vertical-align:top}figcaption{font-size:.85em;color:#555}
img,video{max-width:100%;height:auto;border:1px solid #ddd}nav{font-size:.9em;margin-bottom:1em}"""


def esc(text) -> str:
    return html.escape(str(text), quote=True)


def link(href: str, text: str) -> str:
    return f'<a href="{esc(href)}">{esc(text)}</a>'


def figure(src: str, caption: str, width: int | None = None) -> str:
    size = f' width="{width}"' if width else ""
    return f'<figure><img src="{esc(src)}" alt="{esc(caption)}"{size}><figcaption>{esc(caption)}</figcaption></figure>'


def video(src: str, caption: str, width: int | None = None) -> str:
    """An MP4 (H.264) every browser plays, with controls; `preload="auto"` so its duration is known at once."""
    size = f' width="{width}"' if width else ""
    return (f'<figure><video src="{esc(src)}" controls preload="auto" muted playsinline{size}></video>'
            f'<figcaption>{esc(caption)}</figcaption></figure>')


def table(header: list[str], rows: list[list]) -> str:
    """A table of escaped cells; a cell that is already markup is passed as `Markup(text)`."""
    def cell(value) -> str:
        return value if isinstance(value, Markup) else esc(value)

    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


class Markup(str):
    """Text that is already HTML (a link, a figure) and goes into a page unescaped."""


def page(title: str, body: str, up: str | None = None, head: str = "") -> str:
    """`head`: more <head> lines (core.explorer.head() for pages with interactive tables or a scrubber)."""
    nav = f"<nav>{link(up, '↑ index')}</nav>" if up else ""
    return (f'<!doctype html>\n<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>'
            f"<style>{STYLE}</style>{head}</head>\n<body>{nav}<h1>{esc(title)}</h1>\n{body}\n</body></html>\n")


def write_page(path: str | os.PathLike, title: str, body: str, up: str | None = None, head: str = "") -> Path:
    return write_text_atomic(path, page(title, body, up, head))
