"""Request quotas: token buckets per client, bounded in memory (`server.core.quotas` shares them
across workers). A refusal is `server.core.errors.RateLimited`, answered 429 with Retry-After."""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict

from server.core.errors import RateLimited


class Checked:
    """`check` for a token bucket store with `take`, `rate` and `period` (this module's, the file-backed and
    the database-backed ones): the refusal raised as RateLimited."""

    def check(self, key: str, what: str, n: float = 1) -> None:
        wait = self.take(key, n)
        if wait is not None:
            raise RateLimited(f"too many {what}: at most {self.rate:g} per {self.period:.0f} s; retry in "
                              f"{math.ceil(wait)} s", wait)


class Buckets(Checked):
    """`rate` events per `period` seconds per key, in bursts of up to `rate`.

    At most `max_keys` keys are tracked (the least recently seen are forgotten), so
    the limiter itself cannot be made to grow without bound.
    """

    def __init__(self, rate: int, period: float = 60.0, max_keys: int = 10_000):
        self.rate = max(1, int(rate))
        self.period = float(period)
        self.max_keys = max_keys
        self._state: OrderedDict[str, tuple[float, float]] = OrderedDict()
        self._lock = threading.Lock()

    def take(self, key: str, n: int = 1) -> float | None:
        """Spend n tokens of `key`: None if allowed, else the seconds until they would be."""
        now = time.monotonic()
        per_s = self.rate / self.period
        with self._lock:
            tokens, last = self._state.pop(key, (float(self.rate), now))
            tokens = min(float(self.rate), tokens + (now - last) * per_s)
            wait = None
            if tokens >= n:
                tokens -= n
            else:
                wait = (n - tokens) / per_s
            self._state[key] = (tokens, now)
            while len(self._state) > self.max_keys:
                self._state.popitem(last=False)
            return wait
