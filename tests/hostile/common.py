"""What the hostile-input tests share: the commands, planted payloads, a workspace snapshot and the one-line check."""

from __future__ import annotations

import os
import re
from pathlib import Path

COMMANDS = {
    "assets": "pipelines.make_assets", "dataset": "pipelines.cli", "labels": "labelers.cli", "card": "datacards.cli",
    "train": "training.train", "eval": "training.evaluate", "replay": "training.replay", "policy": "training.recipe",
    "experiments": "training.experiments", "compare": "training.compare", "checkpoint": "training.checkpoint_cli",
    "humans": "pipelines.humans_cli",
}


def command(name: str):
    return __import__(COMMANDS[name], fromlist=["main"])


class Payload:
    """Unpickling this writes `marker`: what a hostile checkpoint would do."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "payload ran"))


class ShellPayload(Payload):
    """The same through os.system, a global torch words in lower case."""

    def __reduce__(self):
        return (os.system, (f"echo payload ran > {self.marker}",))


def plant_evaluations(files: Path) -> None:
    """files/cmp-<kind>/: evaluation folders whose summary.json or episodes.parquet is damaged."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    for kind, summary, episodes in (("summary-binary", b"\x00\x01binary\xff", b"x"), ("summary-text", b"not json at all", b"x"),
                                    ("summary-list", b"[1, 2]", b"x"), ("episodes-garbage", b"{}", os.urandom(2048)),
                                    ("episodes-empty", b"{}", b""), ("episodes-foreign", b"{}", None)):
        folder = files / f"cmp-{kind}"
        folder.mkdir()
        (folder / "summary.json").write_bytes(summary)
        if episodes is None:
            pq.write_table(pa.table({"a": [1, 2]}), folder / "episodes.parquet")
        else:
            (folder / "episodes.parquet").write_bytes(episodes)



def snapshot(folder: Path) -> dict[str, tuple]:
    """Every path under `folder` with its size and modification time (ns): a write, even of the same bytes, changes it."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns, p.is_dir()) for p in sorted(folder.rglob("*"))}


def run_command(name: str, argv: list[str], capsys) -> tuple[int, str, str]:
    capsys.readouterr()
    code = command(name).main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code: int, err: str, needle: str, status: int = 2, head: str = "error: ") -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == status, f"exit {code}, stderr {err!r}"
    assert len(lines) == 1 and lines[0].startswith(head), f"expected one {head!r} line, got {lines}"
    assert re.search(needle, lines[0], flags=re.I), f"{needle!r} not in {lines[0]!r}"
    return lines[0]


V, CK, F, T = "{version}", "{checkpoint}", "{files}", "{out}"  # placeholders filled per workspace


def fill(argv: tuple[str, ...], workspace: Path, out: Path) -> list[str]:
    values = {V: str(workspace / "version"), CK: str(workspace / "runs" / "tiny" / "best.pt"), F: str(workspace / "files"), T: str(out)}
    filled = []
    for arg in argv:
        for key, value in values.items():
            arg = arg.replace(key, value)
        filled.append(arg)
    return filled
