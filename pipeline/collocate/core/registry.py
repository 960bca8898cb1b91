"""One small registry type for every table of named callables (systems, controllers, strain bases,
actuator routings): filled by a decorator when the defining module is imported, read-only afterwards."""

from __future__ import annotations

from types import MappingProxyType
from typing import Callable, Generic, Iterator, Mapping, TypeVar

T = TypeVar("T")


class Registry(Generic[T]):
    """Named callables of one kind (``what`` names the kind in error messages)."""

    def __init__(self, what: str) -> None:
        self._what = what
        self._items: dict[str, T] = {}

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator registering its function under ``name`` (a second, different one is an error)."""

        def deco(item: T) -> T:
            if name in self._items and self._items[name] is not item:
                raise ValueError(f"{self._what} {name!r} is registered twice")
            self._items[name] = item
            return item

        return deco

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __getitem__(self, name: str) -> T:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def names(self) -> tuple[str, ...]:
        """Registered names, sorted."""
        return tuple(sorted(self._items))

    def view(self) -> Mapping[str, T]:
        """Read-only view of the table."""
        return MappingProxyType(self._items)
