"""core: atomic files, strict JSON, TOML into dataclasses, the registry and the command-line frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from core.cli import run
from core.errors import UserError
from core.files import atomic_path, sha256_file, strict_json, write_text_atomic
from core.registry import Registry, UnknownName
from core.tomlfile import build_dataclass, parse_override, read_toml


class Bad(UserError):
    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


def test_a_failed_atomic_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "info.json"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["info.json"]
    with atomic_path(target, suffix=".npy") as tmp:
        assert tmp.name.startswith(".info.json.tmp-") and tmp.suffix == ".npy"
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert sha256_file(target) == "11507a0e2f5e69d5dfa40a62a1bd7b6ee57e6bcd85c67c9b8431b36fff21c437"


def test_strict_json_refuses_duplicates_and_nan():
    assert strict_json('{"a": 1}') == {"a": 1}
    with pytest.raises(ValueError, match="duplicate key 'a'"):
        strict_json('{"a": 1, "a": 2}')
    with pytest.raises(ValueError, match="NaN"):
        strict_json('{"a": NaN}')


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


def test_registry_decorates_refuses_a_second_entry_and_lists_names():
    things = Registry("thing")

    @things.register("a")
    def a():
        return 1

    things.register("b", 2)
    assert list(things) == ["a", "b"] and things["a"]() == 1 and things.get("zz", None) is None
    with pytest.raises(ValueError, match="registered twice"):
        things.register("a", 3)
    with pytest.raises(UnknownName, match=r"unknown thing 'c'; choose one of \['a', 'b'\]"):
        things["c"]


def test_the_cli_frame_turns_user_errors_into_one_line_and_status_2(capsys):
    def failing(argv):
        raise Bad("config key 'x': value 1 is invalid")

    def interrupted(argv):
        raise KeyboardInterrupt

    assert run(lambda argv: 0) == 0
    assert run(failing) == 2
    assert capsys.readouterr().err == "error: config key 'x': value 1 is invalid\n"
    assert run(interrupted, interrupted="rerun to resume") == 130
    assert "interrupted: rerun to resume" in capsys.readouterr().err
    with pytest.raises(ZeroDivisionError):  # a bug keeps its traceback
        run(lambda argv: 1 / 0)


# ---- local worker pools (core.engines)

_PAYLOAD_DIGEST = None


def _keep_digest(payload: bytes) -> None:
    import hashlib
    import time

    global _PAYLOAD_DIGEST
    _PAYLOAD_DIGEST = (hashlib.sha256(payload).hexdigest(), time.time())
    time.sleep(0.5)  # a worker still starting when the other is ready shows as a gap of this much or more


def _report(item: int) -> tuple[int, str, float, int]:
    import os
    import time

    time.sleep(0.2)  # items long enough that both workers take some
    return item, _PAYLOAD_DIGEST[0], _PAYLOAD_DIGEST[1], os.getpid()


def test_local_workers_get_large_init_args_intact_and_start_together():
    """Init arguments over a pipe's 64 KiB (a gallery is ~100 KiB) made spawned workers start one after the
    other (~4 s apart): they now travel through a file and every worker starts at once."""
    import hashlib

    from core.engines import process_map

    payload = np.random.default_rng(0).bytes(1_000_000)
    results = list(process_map(_keep_digest, (payload,), _report, range(8), workers=2, ordered=True))
    assert [r[0] for r in results] == list(range(8))
    assert {r[1] for r in results} == {hashlib.sha256(payload).hexdigest()}
    ready = {pid: at for _, _, at, pid in results}
    assert len(ready) == 2  # both workers took items
    assert max(ready.values()) - min(ready.values()) < 0.5, ready  # initialised side by side, not in turn


def _environment_value(item: int) -> str | None:
    import os

    return os.environ.get("ACTIVEFACE_TEST_VALUE")


def test_local_workers_see_the_environment_of_the_moment_the_pool_starts(monkeypatch):
    """Workers fork from a server started earlier: they must still see the parent's environment as it is
    when the pool starts (a cache folder set in the meantime, say), as spawned workers did."""
    from core.engines import process_map, start_workers

    start_workers("tests.core.test_core")
    monkeypatch.setenv("ACTIVEFACE_TEST_VALUE", "set after the server started")
    assert set(process_map(_keep_digest_free_init, (), _environment_value, range(2), workers=2)) == {"set after the server started"}


def _keep_digest_free_init() -> None:
    pass
