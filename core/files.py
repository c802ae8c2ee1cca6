"""Files written whole or not at all, sha256 of files, and strict JSON.

    from core.files import atomic_path, write_text_atomic, sha256_file
    with atomic_path(Path("runs/a/best.pt")) as tmp:   # a hidden sibling, renamed over the target
        torch.save(state, tmp)
    write_text_atomic(Path("info.json"), text)

A temporary file is a hidden sibling `.<name>.tmp-<pid><suffix>` of its target: a
crash leaves no file under a final name, and `.*tmp-*` finds what a killed run left.
"""

from __future__ import annotations

import hashlib
import json
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """A temporary path next to `path`; moved over `path` when the block ends, removed if it raises.

    `suffix` keeps an extension that a writer needs to see (np.save adds `.npy` otherwise).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}{suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def strict_json(text: str) -> Any:
    """json.loads that refuses duplicate keys and the non-standard NaN / Infinity tokens."""

    def pairs(items):
        keys = [k for k, _ in items]
        duplicates = sorted({k for k in keys if keys.count(k) > 1})
        if duplicates:
            raise ValueError(f"duplicate key {duplicates[0]!r}")
        return dict(items)

    def constant(name):
        raise ValueError(f"{name} is not a number JSON allows")

    return json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
