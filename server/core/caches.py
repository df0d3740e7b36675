"""Bounded caches, sized by the settings, one set per app (`app.state.caches`).

Each is a thread-safe LRU memo: `get(key, make)` returns the kept value or makes, keeps and
returns it, dropping the least recently used beyond `capacity`. The agent processes keep
their own `LRU` of loaded policies (`server.services.players`), sized by `policy_cache` when the
pool starts them: those processes hold no app.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

PROTOCOL_CACHE = 256  # studies whose parsed protocol a worker keeps (a few kB each)


class LRU:
    def __init__(self, capacity: int):
        self.capacity = max(1, int(capacity))
        self._items: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()
        self.loads = 0  # how many values were made (misses), for tests and stats

    def __len__(self) -> int:
        return len(self._items)

    def resize(self, capacity: int) -> None:
        with self._lock:
            self.capacity = max(1, int(capacity))
            self._trim()

    def get(self, key: Hashable, make: Callable[[], Any]) -> Any:
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = make()  # outside the lock: making may take long (a panorama, a checkpoint)
        with self._lock:
            self.loads += 1
            self._items[key] = value
            self._items.move_to_end(key)
            self._trim()
        return value

    def _trim(self) -> None:
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)


@dataclass
class Caches:
    """What one app keeps between requests, besides the live engines (`app.state.lives`)."""

    scenes: LRU  # level scenes drawn on replay and example pages
    example_views: LRU  # a study's "a view with a target / without" PNGs
    protocols: LRU  # a study's parsed protocol by study id (a protocol never changes, a study is never deleted)

    @classmethod
    def from_settings(cls, settings) -> Caches:
        return cls(scenes=LRU(settings.scene_cache), example_views=LRU(settings.example_view_cache),
                   protocols=LRU(PROTOCOL_CACHE))
