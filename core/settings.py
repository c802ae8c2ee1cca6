"""Typed settings of a command, and its flags made from them: each option declared once.

    @dataclass(frozen=True)
    class EvalSettings:
        episodes: int = option(500, "episodes to fly")
        start: str = option("center", "where an episode starts", choices=("center", "random", "any"))
        step_size: float | None = option(None, "metres per move (default: the grid spacing)", show_default=False)
        no_progress: bool = option(False, "no progress bars")

    add_options(parser, EvalSettings)                  # --episodes, --start, --step-size, --no-progress
    settings = from_namespace(EvalSettings, parser.parse_args(argv))   # settings_of(EvalSettings, args) in an execute()
    settings = EvalSettings(episodes=20)               # in code (the recipe, the matrix): no command line

A field's flag is `--<name with dashes>` (or `flag=`; `positional=True`: an argument). Its type comes from the annotation (`int`, `float`, `str`,
`X | None`, `list[X]` / `tuple[X, ...]` with `nargs`), its default and help from `option`; a `bool`
is an on-switch (default False). A field declared with `option()` and no default is a required flag.
Fields without `option` metadata are not flags (something the command fills in itself).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import types
import typing

_NO_DEFAULT = dataclasses.MISSING


def option(default=_NO_DEFAULT, help: str = "", *, choices=None, metavar: str | tuple | None = None,
           nargs: int | str | None = None, show_default: bool = True, flag: str | None = None, repeat: bool = False,
           positional: bool = False):
    """A settings field that is also a command-line flag (see the module doc). `flag`: its spelling when not the field's
    name; `repeat`: a list field given once per value (`--set a=1 --set b=2`); `positional`: an argument, not a flag."""
    meta = {"help": help, "choices": choices, "metavar": metavar, "nargs": nargs, "show_default": show_default, "flag": flag,
            "repeat": repeat, "positional": positional}
    if isinstance(default, (list, dict, set)):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    if default is _NO_DEFAULT:
        return dataclasses.field(metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def flag_of(f: dataclasses.Field) -> str:
    return f.metadata.get("flag") or "--" + f.name.replace("_", "-")


def options_of(cls) -> list[dataclasses.Field]:
    """The fields of a settings class that are flags, in declaration order."""
    return [f for f in dataclasses.fields(cls) if "help" in f.metadata]


def _default(f: dataclasses.Field):
    if f.default is not _NO_DEFAULT:
        return f.default
    if f.default_factory is not _NO_DEFAULT:
        return f.default_factory()
    return _NO_DEFAULT


def default_of(cls, name: str):
    """The default of field `name` of dataclass `cls` (a flag's default read from the value it fills, declared once)."""
    return _default(next(f for f in dataclasses.fields(cls) if f.name == name))


def _base(kind):
    """The type without None (`int | None` -> int)."""
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        parts = [a for a in typing.get_args(kind) if a is not type(None)]
        return parts[0] if len(parts) == 1 else str
    return kind


def add_options(parser: argparse.ArgumentParser, cls) -> argparse.ArgumentParser:
    """Add one flag per option field of `cls` to `parser`."""
    hints = typing.get_type_hints(cls)
    for f in options_of(cls):
        meta, default = f.metadata, _default(f)
        kind = _base(hints[f.name])
        help_text = meta["help"]
        if kind is bool:
            parser.add_argument(flag_of(f), dest=f.name, action="store_true", help=help_text or None)
            continue
        kwargs: dict = {} if meta["positional"] else {"dest": f.name}
        origin = typing.get_origin(kind)
        if meta["repeat"]:
            kwargs["action"] = "append"
        elif origin in (list, tuple):
            kwargs["nargs"] = meta["nargs"] or "+"
            item = typing.get_args(kind)[0]
            if item is not str:
                kwargs["type"] = item
        elif kind is not str:
            kwargs["type"] = kind
        if default is _NO_DEFAULT:
            if not meta["positional"]:
                kwargs["required"] = True
        else:
            kwargs["default"] = default
            if meta["show_default"]:
                help_text = f"{help_text} (default: %(default)s)" if help_text else "(default: %(default)s)"
        for key in ("choices", "metavar"):
            if meta[key] is not None:
                kwargs[key] = meta[key]
        parser.add_argument(f.name if meta["positional"] else flag_of(f), help=help_text or None, **kwargs)
    return parser


def from_namespace(cls, args: argparse.Namespace):
    """Settings of `cls` from a parsed command line (tuple fields get tuples)."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if not hasattr(args, f.name):
            continue
        value = getattr(args, f.name)
        if typing.get_origin(_base(hints[f.name])) is tuple and isinstance(value, list):
            value = tuple(value)
        values[f.name] = value
    return cls(**values)


def settings_of(cls, args):
    """What a command's `execute` runs on: `args` itself when it is `cls` settings built in code (the recipe, the
    experiment matrix), else the settings of its parsed command line."""
    return args if isinstance(args, cls) else from_namespace(cls, args)
