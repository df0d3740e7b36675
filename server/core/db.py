"""The database: engine (SQLite in WAL mode by default), sessions and the write lock."""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from collections.abc import Callable, Iterator
from typing import TypeVar
from urllib.parse import quote

from sqlalchemy import create_engine, event
from sqlalchemy.engine import URL, Engine, make_url
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from server.core import migrate
from server.core.dblocks import (  # noqa: F401  (re-exported: the commands take the locks through here)
    DatabaseInUse,
    claim_database,
    fcntl,
    hold_database,
    read_only_uri,
    release,
    sqlite_file,
    writer_lock_file,
)

T = TypeVar("T")
log = logging.getLogger("vsearch.server")


class Database:
    """One engine and session factory per app; `writing()` serialises SQLite writers.

    SQLite allows one writer at a time and its busy handler sleeps in coarse steps
    (1, 2, 5, 10 ms ...), so writers contending for its lock inflate tail latency and leave
    the CPU idle. Writers queue instead: on a Python lock among the threads of a process, and
    on an flock of a file beside the database among processes (`vsearch serve --workers N`,
    the agent processes), which wakes the next writer the moment the lock is free. Other
    backends do their own locking and get a no-op.
    """

    def __init__(self, url: str, *, sqlite_synchronous: str = "NORMAL", background_checkpoints: bool = False,
                 read_only: bool = False):
        self.url = url
        self.read_only = read_only
        parsed = make_url(url)
        self.is_sqlite = parsed.get_backend_name() == "sqlite"
        on_disk = self.is_sqlite and parsed.database not in (None, "", ":memory:")
        if read_only:  # for commands that only read: the file is never created, migrated or written
            background_checkpoints = False
            on_disk = False  # no writer lock to queue on
            engine_url = _read_only_url(parsed)
        else:
            engine_url = url
        # SQLite's WAL is copied back into the database (a checkpoint, with its fsyncs) by whichever
        # commit crosses 1000 pages, inside that writer's lock: every writer then waits on the disk.
        # The server checkpoints from a thread of its own instead (`start_checkpoints`).
        self.background_checkpoints = background_checkpoints and on_disk
        self._checkpoints: tuple[threading.Thread, threading.Event] | None = None
        kwargs: dict = {}
        if self.is_sqlite:
            kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30}
            if parsed.database and parsed.database != ":memory:" and not read_only:
                kwargs["pool_size"] = 16
                kwargs["max_overflow"] = 48
        elif read_only and parsed.get_backend_name() == "postgresql":
            kwargs["connect_args"] = {"options": "-c default_transaction_read_only=on"}
        else:
            # as many as SQLite's: a sync endpoint's session keeps its connection while FastAPI waits for a
            # request thread to serialise the answer, so with the default 5 + 10, 40 consents at once on
            # PostgreSQL held every connection and every request thread waited for one (30 s, then 500)
            kwargs["pool_size"] = 16
            kwargs["max_overflow"] = 48
        self.engine: Engine = create_engine(engine_url, **kwargs)
        if self.is_sqlite and read_only:

            @event.listens_for(self.engine, "connect")
            def _read_pragmas(dbapi_conn, _record):
                cur = dbapi_conn.cursor()
                cur.execute("PRAGMA busy_timeout=30000")  # no journal_mode: a read-only connection cannot set it
                cur.close()

        elif self.is_sqlite:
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
                if self.background_checkpoints:
                    cur.execute("PRAGMA wal_autocheckpoint=0")
                cur.close()

        self.sessions = sessionmaker(self.engine, expire_on_commit=False, autoflush=False)
        self._write_lock = threading.Lock() if self.is_sqlite else None
        self._flock_path = writer_lock_file(parsed.database) if on_disk else None
        self._flock_fd: tuple[int, int] | None = None  # (pid, fd): a forked child opens its own
        self._held: tuple[int, int | None] | None = None  # (pid, fd) of hold_database
        self.inline = self.is_sqlite or _local_server(parsed)

    def hold(self) -> None:
        """Hold the database as a server does (hold_database) until dispose()."""
        if self._held is None or self._held[0] != os.getpid():
            self._held = (os.getpid(), hold_database(self.url))

    def upgrade(self) -> tuple[str | None, str]:
        """Create or migrate the schema to this vsearch's newest revision (server.core.migrate).

        Raises server.core.migrate.DatabaseTooNew for a database a newer vsearch wrote.
        """
        if self.read_only:
            raise RuntimeError(f"{self.url} was opened read-only; a migration needs Database(url)")
        return migrate.upgrade(self.engine, self.url)

    @contextlib.contextmanager
    def writing(self) -> Iterator[None]:
        """Hold this around flush + commit of a write transaction."""
        if self._write_lock is None:
            yield
            return
        with self._write_lock:
            fd = self._process_lock_fd()
            if fd is None:
                yield
                return
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fd, fcntl.LOCK_UN)

    def _process_lock_fd(self) -> int | None:
        """This process's descriptor of the writer lock file (None for an in-memory database)."""
        if self._flock_path is None or fcntl is None:
            return None
        if self._flock_fd is None or self._flock_fd[0] != os.getpid():
            self._flock_fd = (os.getpid(), os.open(self._flock_path, os.O_RDWR | os.O_CREAT, 0o600))
        return self._flock_fd[1]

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

    async def run(self, work: Callable[[Session], T]) -> T:
        """`work(session)` for an async endpoint, in a fresh session that is closed after it.

        On SQLite, or a PostgreSQL server on this machine, it runs right here on the event loop:
        a trip to the thread pool cost more than the step it carried (0.65 of 1.8 ms of CPU
        in-process), and steps/s under saturation rose 1.5x on PostgreSQL without it. A server
        across a network makes every statement wait a round trip, so its work goes to the thread
        pool and the loop serves other requests meanwhile.
        """
        if self.inline:
            return self._in_session(work)
        return await run_in_threadpool(self._in_session, work)

    def _in_session(self, work: Callable[[Session], T]) -> T:
        with self.sessions() as session:
            return work(session)

    def start_checkpoints(self, every_s: float = 0.5) -> None:
        """Checkpoint the WAL every `every_s` from a background thread (PASSIVE: it never waits for,
        or blocks, a reader or a writer). Only with `background_checkpoints`; stopped by dispose()."""
        if not self.background_checkpoints or self._checkpoints is not None:
            return
        stop = threading.Event()

        def run() -> None:
            while not stop.wait(every_s):
                try:
                    with self.engine.connect() as conn:
                        conn.exec_driver_sql("PRAGMA wal_checkpoint(PASSIVE)")
                except Exception as err:  # a busy or vanished file: the next round tries again
                    log.debug("WAL checkpoint skipped: %s", err)

        thread = threading.Thread(target=run, name="vsearch-wal-checkpoint", daemon=True)
        thread.start()
        self._checkpoints = (thread, stop)

    def dispose(self) -> None:
        if self._checkpoints is not None:
            thread, stop = self._checkpoints
            stop.set()
            thread.join(timeout=10)
            self._checkpoints = None
        self.engine.dispose()
        if self._flock_fd is not None and self._flock_fd[0] == os.getpid():
            os.close(self._flock_fd[1])
        self._flock_fd = None
        if self._held is not None and self._held[0] == os.getpid():
            release(self._held[1])
        self._held = None


def _read_only_url(parsed: URL) -> URL:
    """The URL of a read-only connection to the same database."""
    if parsed.get_backend_name() != "sqlite" or not parsed.database or parsed.database == ":memory:":
        return parsed
    database = parsed.database if parsed.database.startswith("file:") else f"file:{quote(os.path.abspath(parsed.database))}"
    return parsed.set(database=database, query={**parsed.query, "mode": "ro", "uri": "true"})


def _local_server(url) -> bool:
    """A database server reached through a unix socket or the loopback interface."""
    host = url.host or url.query.get("host")
    if isinstance(host, tuple):
        host = host[0]
    return host is None or host.startswith("/") or host in {"localhost", "127.0.0.1", "::1"}
