"""Files written whole or not at all, sha256 of files, and strict JSON.

    from core.files import atomic_path, write_text_atomic, sha256_file
    with new_folder(Path("out/wheels")) as wheels:    # made with its parents, removed again if the block raises
    with atomic_path(Path("runs/a/best.pt")) as tmp:   # a hidden sibling, renamed over the target
        torch.save(state, tmp)
    write_text_atomic(Path("info.json"), text)
    text = json_text(value)                            # JSON with finite numbers only (allow_nan=False)
    text = read_text(Path("x.toml"), ConfigError, "config file")  # UTF-8 text, or one error naming the file

A temporary file is a hidden sibling `.<name>.tmp-<pid><suffix>` of its target: a
crash leaves no file under a final name, and `.*tmp-*` finds what a killed run left.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from core.errors import ArgumentError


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


@contextmanager
def new_folder(folder: str | os.PathLike) -> Iterator[Path]:
    """`folder`, made with its missing parents; if the block raises, what was made here is removed again."""
    path = Path(folder).absolute()
    missing = [p for p in (path, *path.parents) if not p.exists()]
    path.mkdir(parents=True, exist_ok=True)
    try:
        yield path
    except BaseException:
        if missing:
            shutil.rmtree(missing[-1], ignore_errors=True)
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def json_text(value: Any, indent: int | None = 2, sort_keys: bool = False) -> str:
    """JSON as every file of ours is written: standard numbers only (NaN / Infinity raise ValueError), a final newline."""
    return json.dumps(value, indent=indent, sort_keys=sort_keys, allow_nan=False) + "\n"


def read_text(path: str | os.PathLike, error: type[Exception], what: str) -> str:
    """A UTF-8 text file; `error` says so when it is binary or another encoding."""
    data = Path(path).read_bytes()
    if b"\x00" in data:
        raise error(f"{what} {str(path)!r} is a binary file, not text; pass the right file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: {exc.reason}); save it as UTF-8") from exc


def check_name(name: str | None, flag: str) -> None:
    """A run or folder name is one path component: it cannot lead outside the folder it names a child of, and holds no
    control character (a newline in a folder name breaks every listing and log that shows it)."""
    if name is not None and (not name or name in (".", "..") or any(c in name for c in "/\\\0")
                             or any(ord(c) < 32 or ord(c) == 127 for c in name)):
        raise ArgumentError(f"{flag} {name!r} must be a single folder name (no '/', no control character, not '.' or '..')")


def check_writable(folder: str | os.PathLike, flag: str) -> None:
    """ArgumentError, before any work, when `folder` cannot be made or written: its nearest existing
    ancestor is a file, read-only, or not writable by this user."""
    if any(ord(c) < 32 or ord(c) == 127 for c in str(folder)):
        raise ArgumentError(f"{flag} {str(folder)!r} holds a control character (newline, tab, ...); pass a path without one")
    path = Path(folder).expanduser().absolute()
    existing = next(p for p in (path, *path.parents) if p.exists() or p == p.parent)
    if not existing.is_dir():
        raise ArgumentError(f"{flag} {str(folder)!r}: {existing} is a file, not a folder; pass a folder path")
    if os.statvfs(existing).f_flag & os.ST_RDONLY:
        raise ArgumentError(f"{flag} {str(folder)!r}: {existing} is on a Read-only file system; pass a folder on a writable one")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ArgumentError(f"{flag} {str(folder)!r}: {existing} is read-only or not writable by this user; pass a writable folder")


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
