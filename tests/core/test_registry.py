"""core.registry: named entries, one each, unknown names listed."""

from __future__ import annotations

import pytest

from core.registry import Registry, UnknownName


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
