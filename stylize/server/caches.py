"""Caches with a byte budget: :class:`ByteLRU`.

Everything the server keeps between requests is keyed by what requests ask for (a preset, a
size, a mesh), so without a bound a client could grow it without end by asking for distinct
things. Each cache here has a budget in bytes, drops its least recently used entries beyond
it and hands each dropped value to ``on_evict`` (which releases its GPU objects: the caches
that hold GPU objects live on the render thread, so eviction happens there too).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any


class ByteLRU:
    """Least-recently-used entries within ``budget`` bytes (each entry's size given by the
    caller when it is put). The newest entry is always kept, even when it alone is over the
    budget: a request must be able to use what it just made."""

    def __init__(self, name: str, budget: int, on_evict: Callable[[Any], None] | None = None):
        self.name = name
        self.budget = int(budget)
        self._on_evict = on_evict
        self._entries: OrderedDict[Hashable, tuple[Any, int]] = OrderedDict()
        self._lock = threading.Lock()  # stats are read from the event loop's thread
        self.bytes = 0
        self.evictions = 0
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._entries

    def get(self, key: Hashable, default=None):
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                self.misses += 1
                return default
            self._entries.move_to_end(key)
            self.hits += 1
            return entry[0]

    def put(self, key: Hashable, value, nbytes: int) -> None:
        """Keep ``value`` (``nbytes`` large) under ``key``, evicting older entries beyond the
        budget."""
        dropped = []
        with self._lock:
            old = self._entries.pop(key, None)
            if old is not None:
                self.bytes -= old[1]
                if old[0] is not value:
                    dropped.append(old[0])
            self._entries[key] = (value, int(nbytes))
            self.bytes += int(nbytes)
            while self.bytes > self.budget and len(self._entries) > 1:
                _, (evicted, size) = self._entries.popitem(last=False)
                self.bytes -= size
                self.evictions += 1
                dropped.append(evicted)
        for value in dropped:
            self._evict(value)

    def get_or_make(self, key: Hashable, make: Callable[[], tuple[Any, int]]):
        """The value under ``key``; else ``make()`` -> (value, bytes), kept and returned."""
        value = self.get(key, _MISSING)
        if value is _MISSING:
            value, nbytes = make()
            self.put(key, value, nbytes)
        return value

    def pop(self, key: Hashable) -> None:
        """Drop ``key`` (releasing its value), if present."""
        with self._lock:
            entry = self._entries.pop(key, None)
            if entry is not None:
                self.bytes -= entry[1]
        if entry is not None:
            self._evict(entry[0])

    def clear(self) -> None:
        with self._lock:
            values = [value for value, _ in self._entries.values()]
            self._entries.clear()
            self.bytes = 0
        for value in values:
            self._evict(value)

    def values(self) -> list:
        with self._lock:
            return [value for value, _ in self._entries.values()]

    def stats(self) -> dict:
        with self._lock:
            return {"bytes": self.bytes, "budget": self.budget, "entries": len(self._entries),
                    "evictions": self.evictions, "hits": self.hits, "misses": self.misses}

    def _evict(self, value) -> None:
        if self._on_evict is not None:
            self._on_evict(value)


_MISSING = object()


def release_value(value) -> None:
    """``on_evict`` for values that own GPU objects (anything with ``release()``)."""
    release = getattr(value, "release", None)
    if release is not None:
        release()
