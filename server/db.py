"""The database: engine (SQLite in WAL mode by default), sessions and the write lock."""

from __future__ import annotations

import contextlib
import threading
from typing import Iterator

from sqlalchemy import create_engine, event, inspect, text
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from .models import Base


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

    def create_all(self) -> None:
        try:
            Base.metadata.create_all(self.engine)
        except OperationalError:  # another worker created a table between our check and our CREATE
            Base.metadata.create_all(self.engine)
        self.add_missing_columns()

    def add_missing_columns(self) -> None:
        """Columns (and their indexes) added to the models since a database was created: ALTER TABLE ADD.

        Only additive changes: every added column is nullable or has a server default.
        """
        existing = inspect(self.engine)
        for table in Base.metadata.sorted_tables:
            if not existing.has_table(table.name):
                continue
            have = {c["name"] for c in existing.get_columns(table.name)}
            added = [c for c in table.columns if c.name not in have]
            for column in added:
                ddl = f"ALTER TABLE {table.name} ADD COLUMN {column.name} {column.type.compile(self.engine.dialect)}"
                if column.server_default is not None:
                    ddl += f" DEFAULT {column.server_default.arg}"
                try:
                    with self.engine.begin() as conn:
                        conn.execute(text(ddl))
                except OperationalError:  # another worker added it first
                    pass
            if added:
                for index in table.indexes:
                    try:
                        index.create(self.engine, checkfirst=True)
                    except OperationalError:
                        pass

    @contextlib.contextmanager
    def writing(self) -> Iterator[None]:
        """Hold this around flush + commit of a write transaction."""
        if self._write_lock is None:
            yield
            return
        with self._write_lock:
            yield

    def session(self) -> Session:
        return self.sessions()

    def dispose(self) -> None:
        self.engine.dispose()
