"""The database: engine (SQLite in WAL mode by default), sessions and the write lock."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from sqlalchemy import create_engine, event
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.orm import Session, sessionmaker


class Database:
    """One engine and session factory per app; `writing()` serialises SQLite writers.

    SQLite allows one writer at a time and its busy handler sleeps in coarse steps
    (1, 2, 5, 10 ms ...), so many threads contending for the lock inflate tail latency.
    Queuing writers on a Python lock inside the process keeps every commit short and
    the tail flat. Other backends do their own locking and get a no-op.
    """

    def __init__(self, url: str, *, sqlite_synchronous: str = "NORMAL"):
        self.url = url
        parsed = make_url(url)
        self.is_sqlite = parsed.get_backend_name() == "sqlite"
        kwargs: dict = {}
        if self.is_sqlite:
            kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30}
            if parsed.database and parsed.database != ":memory:":
                kwargs["pool_size"] = 16
                kwargs["max_overflow"] = 48
        self.engine: Engine = create_engine(url, **kwargs)
        if self.is_sqlite:
            synchronous = sqlite_synchronous.upper()
            if synchronous not in {"OFF", "NORMAL", "FULL", "EXTRA"}:
                raise ValueError(f"sqlite_synchronous must be OFF, NORMAL, FULL or EXTRA, got {sqlite_synchronous!r}")

            @event.listens_for(self.engine, "connect")
            def _pragmas(dbapi_conn, _record):
                cur = dbapi_conn.cursor()
                cur.execute("PRAGMA journal_mode=WAL")
                cur.execute(f"PRAGMA synchronous={synchronous}")
                cur.execute("PRAGMA foreign_keys=ON")
                cur.execute("PRAGMA busy_timeout=30000")
                cur.close()

        self.sessions = sessionmaker(self.engine, expire_on_commit=False, autoflush=False)
        self._write_lock = threading.Lock() if self.is_sqlite else None

    def upgrade(self) -> tuple[str | None, str]:
        """Create or migrate the schema to this vsearch's newest revision (server.migrate).

        Raises server.migrate.DatabaseTooNew for a database a newer vsearch wrote.
        """
        from . import migrate

        return migrate.upgrade(self.engine, self.url)

    @contextlib.contextmanager
    def writing(self) -> Iterator[None]:
        """Hold this around flush + commit of a write transaction."""
        if self._write_lock is None:
            yield
            return
        with self._write_lock:
            yield

    @contextlib.contextmanager
    def transaction(self, session: Session) -> Iterator[Session]:
        """One write transaction: the write lock held, committed at the end, rolled back on any error."""
        with self.writing():
            try:
                yield session
                session.commit()
            except BaseException:
                session.rollback()
                raise

    def session(self) -> Session:
        return self.sessions()

    def dispose(self) -> None:
        self.engine.dispose()
