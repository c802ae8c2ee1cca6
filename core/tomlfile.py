"""TOML files into frozen dataclasses, with errors that name the key, the value and the fix.

    from core.tomlfile import read_toml, build_dataclass, parse_override
    data = read_toml("configs/smoke.toml", ConfigError, "config file", "configs/default.toml")
    config = build_dataclass(SweepConfig, data, "", ConfigError)   # nested dataclasses, typed fields
    keys, value = parse_override("grid.cols=6")                    # (["grid", "cols"], 6)

`error` is the caller's UserError subclass; it is raised as error(message, key) when
it accepts a key (ConfigError does), else error(message).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
import tomllib
from pathlib import Path
from typing import Any, get_type_hints

from core.files import read_text


def read_toml(path: str | os.PathLike, error: type[Exception], what: str, example: str) -> dict[str, Any]:
    """A TOML file as a dict; `error` names the file when it is missing or malformed."""
    path = Path(path)
    if not path.is_file():
        raise error(f"{what} {str(path)!r} not found; pass an existing file such as {example}")
    text = read_text(path, error, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {str(path)!r} is not valid TOML: {exc}") from exc
    except RecursionError as exc:
        raise error(f"{what} {str(path)!r} nests arrays or tables too deeply to read; flatten it") from exc


def build_dataclass(cls: type, data: Any, where: str, error: type[Exception]) -> Any:
    """`cls(**data)` with nested dataclasses built alike and every value checked against its type hint."""
    if not isinstance(data, dict):
        raise _error(error, f"config section {where!r} must be a table, got {data!r}", where or None)
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        full = f"{where}.{unknown[0]}" if where else unknown[0]
        raise _error(error, f"unknown config key {full!r}; valid keys here: {sorted(fields)}", full)
    kwargs = {}
    for name, value in data.items():
        key = f"{where}.{name}" if where else name
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = build_dataclass(hint, value, key, error)
        else:
            kwargs[name] = coerce(value, hint, key, error)
    return cls(**kwargs)


def coerce(value: Any, hint: Any, key: str, error: type[Exception]) -> Any:
    """`value` as the type `hint` (bool, int, float, str, tuple[T, ...], tuple[A, B]) or `error` naming `key`."""
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise _error(error, f"config key {key!r}: value {value!r} is not a finite number", key)
            return float(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    elif getattr(hint, "__origin__", None) is tuple and hint.__args__[-1] is Ellipsis:
        if isinstance(value, (list, tuple)):
            return tuple(coerce(v, hint.__args__[0], key, error) for v in value)
    elif getattr(hint, "__origin__", None) is tuple:
        if isinstance(value, (list, tuple)) and len(value) == len(hint.__args__):
            return tuple(coerce(v, t, key, error) for v, t in zip(value, hint.__args__))
    raise _error(error, f"config key {key!r}: value {value!r} is not a valid {type_name(hint)}", key)


def type_name(hint: Any) -> str:
    if getattr(hint, "__origin__", None) is tuple and hint.__args__[-1] is Ellipsis:
        return f"list of {type_name(hint.__args__[0])}"
    if getattr(hint, "__origin__", None) is tuple:
        return f"list of {len(hint.__args__)} numbers"
    return hint.__name__


Override = str | tuple[str, Any]  # "section.key=value" text (the command line), or ("section.key", value) built by code


def parse_override(text: Override, error: type[Exception]) -> tuple[list[str], Any]:
    """`section.key=value` as (["section", "key"], value); the value is TOML, or a bare string.

    A (key, value) pair is taken as it is: code passes paths and names as values, never as TOML text.
    """
    if isinstance(text, tuple):
        key, value = text
        return key.split("."), value
    if "=" not in text:
        raise error(f"override {text!r} must look like section.key=value (e.g. grid.cols=6)")
    key, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = raw  # bare strings need no quotes on the command line
    return key.strip().split("."), value


def _error(error: type[Exception], message: str, key: str | None) -> Exception:
    takes_key = len(inspect.signature(error).parameters) > 1
    return error(message, key) if takes_key else error(message)
