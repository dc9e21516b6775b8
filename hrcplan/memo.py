"""What a process keeps of work it did lately, to use again: a sweep's runs meet the same
problems, plans and verdicts again and again."""

from __future__ import annotations

import threading
from collections.abc import Hashable
from typing import Any, Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class Recent(Generic[K, V]):
    """The last ``size`` values put, by key (when full, the oldest makes room); shared
    safely by a process's threads (a portfolio's variants, Dask's workers)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: dict[K, V] = {}
        self._lock = threading.Lock()

    def get(self, key: K) -> V | None:
        with self._lock:
            return self._items.get(key)

    def put(self, key: K, value: V) -> None:
        with self._lock:
            if key not in self._items and len(self._items) >= self.size:
                del self._items[next(iter(self._items))]
            self._items[key] = value

    def clear(self) -> None:
        with self._lock:
            self._items.clear()

    def __len__(self) -> int:
        return len(self._items)

    def __getstate__(self) -> dict[str, object]:  # pickled with what holds it, lock aside
        with self._lock:
            return {"size": self.size, "items": dict(self._items)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.size, self._items, self._lock = state["size"], state["items"], threading.Lock()
