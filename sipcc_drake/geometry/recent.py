"""A small in-memory memo of the last few results, by key (least recently used dropped first).

The solver asks the geometry the same question again within a few calls (one index set at many
configurations, the line search's full step once more, LSO an unchanged deepest point): a dict
lookup answers it. Keys are hashable (bytes of arrays, tuples); values are stored as given, so
callers copy what they hand out if the caller may modify it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class RecentResults(Generic[V]):
    """The values of the last ``size`` keys put, most recently used last."""

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ValueError(f"RecentResults: size must be >= 1, got {size}")
        self.size = size
        self._items: OrderedDict[Hashable, V] = OrderedDict()

    def get(self, key: Hashable) -> V | None:
        """The value stored under key (now the most recent), or None."""
        value = self._items.get(key)
        if value is not None:
            self._items.move_to_end(key)
        return value

    def put(self, key: Hashable, value: V) -> None:
        """Store value under key, dropping the least recently used beyond size."""
        self._items[key] = value
        self._items.move_to_end(key)
        if len(self._items) > self.size:
            self._items.popitem(last=False)

    def __len__(self) -> int:
        return len(self._items)
