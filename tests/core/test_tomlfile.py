"""core.tomlfile: TOML into nested frozen dataclasses, overrides, unreadable files."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from core.errors import UserError
from core.tomlfile import build_dataclass, parse_override, read_toml


class Bad(UserError):
    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Inner:
    size: int = 1
    pair: tuple[float, float] = (0.0, 1.0)


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)


def test_toml_into_nested_dataclasses_names_the_bad_key(tmp_path):
    assert build_dataclass(Outer, {"inner": {"size": 3, "pair": [1, 2]}}, "", Bad) == Outer("x", Inner(3, (1.0, 2.0)))
    with pytest.raises(Bad, match="unknown config key 'inner.colour'") as info:
        build_dataclass(Outer, {"inner": {"colour": 1}}, "", Bad)
    assert info.value.key == "inner.colour"
    with pytest.raises(Bad, match="'inner.size': value 'big' is not a valid int"):
        build_dataclass(Outer, {"inner": {"size": "big"}}, "", Bad)
    assert parse_override("inner.size=4", Bad) == (["inner", "size"], 4)
    assert parse_override("name=plain words", Bad) == (["name"], "plain words")
    (tmp_path / "bad.toml").write_text("a = = 1")
    with pytest.raises(Bad, match="not valid TOML"):
        read_toml(tmp_path / "bad.toml", Bad, "config file", "configs/smoke.toml")
    with pytest.raises(Bad, match="not found; pass an existing file such as configs/smoke.toml"):
        read_toml(tmp_path / "none.toml", Bad, "config file", "configs/smoke.toml")
