"""One thread-safe LRU map bounded by entries and bytes, used for every cache in corridor.

Each value is stored with its size in bytes (given on ``put`` or measured by the cache's
``size_of`` function); least recently used entries are evicted until both limits hold. A cache
with ``max_entries <= 0`` is off: ``put`` stores nothing.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class LRUStats:
    """A snapshot of one cache's counters and limits."""

    entries: int
    bytes: int
    hits: int
    misses: int
    evictions: int
    invalidations: int
    max_entries: int
    max_bytes: int


class LRUCache:
    """A thread-safe LRU map bounded by ``max_entries`` and ``max_bytes`` (0 entries = off).

    ``size_of(value)`` gives a value's size when ``put`` is called without ``nbytes``."""

    def __init__(self, max_entries: int, max_bytes: int, size_of: Callable[[Any], int] | None = None) -> None:
        self.max_entries = int(max_entries)
        self.max_bytes = int(max_bytes)
        self._size_of = size_of
        self._items: OrderedDict[Hashable, tuple[Any, int]] = OrderedDict()
        self._lock = threading.Lock()
        self.bytes = 0
        self.hits = 0
        self.misses = 0
        self.evictions = 0
        self.invalidations = 0

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def get(self, key: Hashable) -> Any | None:
        """The value under ``key`` (now most recently used) or None."""
        with self._lock:
            item = self._items.get(key)
            if item is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return item[0]

    def put(self, key: Hashable, value: Any, nbytes: int | None = None) -> bool:
        """Store ``value`` (``nbytes`` large, else ``size_of(value)``); evicts least recently used
        entries to fit. Returns False when the cache is off or the value alone exceeds ``max_bytes``."""
        if nbytes is None:
            if self._size_of is None:
                raise TypeError("LRUCache.put needs nbytes when the cache has no size_of function")
            nbytes = int(self._size_of(value))
        if self.max_entries <= 0 or nbytes > self.max_bytes:
            return False
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self.bytes -= old[1]
            self._items[key] = (value, nbytes)
            self.bytes += nbytes
            while len(self._items) > self.max_entries or self.bytes > self.max_bytes:
                _, (_, size) = self._items.popitem(last=False)
                self.bytes -= size
                self.evictions += 1
        return True

    def get_or_put(self, key: Hashable, make: Callable[[], Any], nbytes: int | None = None) -> Any:
        """The value under ``key``, else ``make()`` stored under it (computed outside the lock, so
        two threads may both compute; the first stored value wins). The made value is returned
        even when it does not fit."""
        found = self.get(key)
        if found is not None:
            return found
        made = make()
        with self._lock:
            item = self._items.get(key)
            if item is not None:
                self._items.move_to_end(key)
                return item[0]
        self.put(key, made, nbytes)
        return made

    def snapshot(self) -> list[tuple[Hashable, Any]]:
        """Every ``(key, value)``, least recently used first (a copy; no hit counted)."""
        with self._lock:
            return [(key, item[0]) for key, item in self._items.items()]

    def remove_if(self, predicate: Callable[[Hashable], bool]) -> int:
        """Drop every entry whose key satisfies ``predicate``; returns how many."""
        with self._lock:
            doomed = [key for key in self._items if predicate(key)]
            for key in doomed:
                self.bytes -= self._items.pop(key)[1]
            self.invalidations += len(doomed)
        return len(doomed)

    def clear(self) -> int:
        """Drop everything; returns how many entries were dropped."""
        return self.remove_if(lambda _key: True)

    def stats(self) -> LRUStats:
        """Entries, bytes, hits, misses, evictions, invalidations and the limits."""
        with self._lock:
            return LRUStats(
                len(self._items), self.bytes, self.hits, self.misses, self.evictions, self.invalidations,
                self.max_entries, self.max_bytes,
            )
