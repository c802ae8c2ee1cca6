"""Named entries a user picks by name (engines, face backends, backbones, policies, label rules).

    from core.registry import Registry
    BACKBONES = Registry("backbone")
    @BACKBONES.register("resnet18")
    def resnet18(pretrained): ...
    BACKBONES["resnet18"]; list(BACKBONES)   # BACKBONES["x"]: UnknownName

An unknown name raises UnknownName (a UserError) listing what is registered; every
registry is covered by invariant tests parametrised over its entries.
"""

from __future__ import annotations

from typing import Generic, Iterator, Mapping, TypeVar

from core.errors import UserError

T = TypeVar("T")


class UnknownName(UserError, KeyError):
    """A name that no entry of a registry carries."""

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0])


class Registry(Mapping[str, T], Generic[T]):
    def __init__(self, kind: str, entries: dict[str, T] | None = None):
        self.kind = kind
        self._entries: dict[str, T] = dict(entries or {})

    def register(self, name: str, entry: T | None = None):
        """Add `entry` under `name`; without `entry`, a decorator that adds what it decorates."""
        if entry is not None:
            self._add(name, entry)
            return entry

        def decorate(value: T) -> T:
            self._add(name, value)
            return value

        return decorate

    def _add(self, name: str, entry: T) -> None:
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._entries[name] = entry

    def __getitem__(self, name: str) -> T:
        if name not in self._entries:
            raise UnknownName(f"unknown {self.kind} {name!r}; choose one of {sorted(self._entries)}")
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

