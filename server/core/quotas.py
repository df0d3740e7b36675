"""Per-client quotas that every worker process shares: token buckets kept in the database.

`limits.Buckets` counts in one process's memory, so with `vsearch serve --workers 2` each
worker gave one address its own quota (10 joins became 13, 84 big episodes 115). A
`SharedBuckets` keeps each bucket as a row of `rate_buckets` (migration 0008), keyed
`<quota>:<client address>`, and spends from it in one short write transaction: a conditional
UPDATE that refills and spends at once, so two workers (or two threads) can never both spend
the last token. On SQLite the transaction holds the writer lock every process queues on; on
PostgreSQL the UPDATE takes the row lock and re-reads the row it waited for.

A row untouched for a whole period is full again: each quota deletes its stale rows about once a
period, so the table holds only the clients of the last minute or so. A database that cannot be
written just then (an error, not a refusal) falls back on this worker's own bucket, with a warning:
a quota is a bound on abuse, never a reason to refuse everyone.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import OrderedDict

from sqlalchemy import case, delete, select, update
from sqlalchemy.exc import IntegrityError, OperationalError

from server.core import models
from server.core.db import Database
from server.core.limits import Buckets, Checked

log = logging.getLogger("vsearch.server")
KEY_MAX = 160  # rate_buckets.key
REFUSED_KEYS = 10_000  # refused clients remembered per quota (the least recent are forgotten)


class SharedBuckets(Checked):
    """`rate` tokens per `period` seconds per client, in bursts of up to `rate`, shared by all workers.

    The same interface as `limits.Buckets` (take / check), so call sites do not change.
    """

    def __init__(self, db: Database, name: str, rate: float, period: float = 60.0):
        self.db = db
        self.name = name
        self.rate = max(1.0, float(rate))
        self.period = float(period)
        self._prefix = f"{name}:"
        self._next_prune = 0.0
        self._prune_lock = threading.Lock()
        self._fallback = Buckets(max(1, int(self.rate)), self.period)
        # client -> (monotonic time until which the shared bucket cannot hold n tokens, n): other workers
        # only spend from it, so until then this worker refuses without a trip to the database, and a
        # flood of refused requests costs no write transactions
        self._refused: OrderedDict[str, tuple[float, float]] = OrderedDict()
        self._refused_lock = threading.Lock()

    def _key(self, client: str) -> str:
        return (self._prefix + client)[:KEY_MAX]

    def take(self, client: str, n: float = 1) -> float | None:
        """Spend n tokens of `client`: None if allowed, else the seconds until they would be."""
        now = time.monotonic()
        wait = self.refused(client, n)
        if wait is not None:
            return wait
        wait = self._shared(client, n)
        if wait is not None:
            with self._refused_lock:
                self._refused[client] = (now + wait, n)
                while len(self._refused) > REFUSED_KEYS:
                    self._refused.popitem(last=False)
        return wait

    def refused(self, client: str, n: float = 1) -> float | None:
        """The seconds until `client` could have n tokens, where this worker already knows it cannot now (a
        refusal it gave); None where only the database can tell. No I/O: for the event loop."""
        now = time.monotonic()
        with self._refused_lock:
            refused = self._refused.get(client)
            if refused is None:
                return None
            if refused[0] > now and n >= refused[1]:
                return refused[0] - now
            del self._refused[client]
        return None

    def _shared(self, client: str, n: float) -> float | None:
        key = self._key(client)
        for _attempt in range(3):  # a first insert that met another worker's goes round again
            try:
                return self._take(key, float(n))
            except IntegrityError:
                continue
            except OperationalError as err:
                log.warning("quota %s counted in this worker only: the database could not be written (%s)",
                            self.name, type(err).__name__)
                return self._fallback.take(client, max(1, math.ceil(n)))
        return self._fallback.take(client, max(1, math.ceil(n)))

    def _take(self, key: str, n: float) -> float | None:
        now = time.time()
        per_s = self.rate / self.period
        B = models.RateBucket
        # refilled since its stamp (never below what it held: clocks of two processes may differ a little)
        gained = case((B.stamp < now, (now - B.stamp) * per_s), else_=0.0)
        refilled = case((B.tokens + gained > self.rate, self.rate), else_=B.tokens + gained)
        with self.db.session() as session, self.db.transaction(session):
            spent = session.execute(
                update(B).where(B.key == key, refilled >= n).values(tokens=refilled - n, stamp=now)
                .execution_options(synchronize_session=False)).rowcount
            if spent:
                wait = None
            else:
                row = session.execute(select(B.tokens, B.stamp).where(B.key == key)).one_or_none()
                if row is None and n <= self.rate:
                    session.add(B(key=key, tokens=self.rate - n, stamp=now))
                    session.flush()  # IntegrityError here: another process inserted it first; go round
                    wait = None
                else:
                    tokens = self.rate if row is None else min(self.rate, row.tokens + max(0.0, now - row.stamp) * per_s)
                    wait = (n - tokens) / per_s
            self._prune(session, now)
        return wait

    def _prune(self, session, now: float) -> None:
        """Delete this quota's rows untouched for a period (they are full again); about once a period."""
        with self._prune_lock:
            if now < self._next_prune:
                return
            self._next_prune = now + self.period
        B = models.RateBucket
        session.execute(delete(B).where(B.key.startswith(self._prefix, autoescape=True), B.stamp < now - self.period)
                        .execution_options(synchronize_session=False))

    def rows(self) -> int:
        """How many clients this quota holds a row for (for tests and the admin's stats)."""
        with self.db.session() as session:
            return len(session.scalars(select(models.RateBucket.key).where(
                models.RateBucket.key.startswith(self._prefix, autoescape=True))).all())
