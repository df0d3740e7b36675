"""The database file's process-wide locks: lock files beside an SQLite database, never the file itself."""

from __future__ import annotations

import logging
import os
from urllib.parse import quote

from sqlalchemy.engine import URL, make_url

try:
    import fcntl
except ImportError:  # not on POSIX: writers of different processes fall back on SQLite's busy handler
    fcntl = None

log = logging.getLogger("vsearch.server")

# Nothing but SQLite may open an SQLite database file (or its -wal and -shm): closing any descriptor
# of a file drops every fcntl lock this process holds on it, SQLite's included, and another process
# then believes it has the last connection and checkpoints and deletes the WAL under a live server.
# Process-wide locks therefore live in lock files beside the database:
# - `<db>-writer.lock`: writers queue on it (`Database.writing`), and so do schema migrations;
# - `<db>-server.lock`: every process that serves the database holds it shared for as long as it
#   runs (`hold_database`), so `vsearch db upgrade`, which needs it exclusive, can tell.


class DatabaseInUse(RuntimeError):
    """A running server holds the database, so it cannot be upgraded now."""


def sqlite_file(url: str | URL) -> str | None:
    """The file of an on-disk SQLite URL; None for other backends, in-memory databases and `file:` URIs."""
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite" or not parsed.database or parsed.database == ":memory:" \
            or parsed.database.startswith("file:"):
        return None
    return parsed.database


def writer_lock_file(database: str) -> str:
    return f"{database}-writer.lock"


def server_lock_file(database: str) -> str:
    return f"{database}-server.lock"


def read_only_uri(database: str) -> str:
    """An SQLite URI that opens `database` read-only: it never creates the file, writes it or deletes its WAL."""
    return f"file:{quote(os.path.abspath(database))}?mode=ro"


def _lock_fd(path: str) -> int:
    return os.open(path, os.O_RDWR | os.O_CREAT, 0o600)


def hold_database(url: str) -> int | None:
    """Mark the database as served by this process until the returned descriptor is closed.

    A shared flock on `<db>-server.lock`: any number of server processes hold it together (the
    parent of `vsearch serve --workers N` and each worker), and `vsearch db upgrade` cannot take
    it exclusively while one does. Waits while an upgrade runs. None where there is no file to lock.
    """
    database = sqlite_file(url)
    if database is None or fcntl is None:
        return None
    fd = _lock_fd(server_lock_file(database))
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        log.warning("waiting for `vsearch db upgrade` on %s to finish", database)
        fcntl.flock(fd, fcntl.LOCK_SH)
    return fd


def claim_database(url: str) -> int | None:
    """The server lock taken exclusively, for a schema upgrade; DatabaseInUse while a server holds it."""
    database = sqlite_file(url)
    if database is None or fcntl is None:
        return None
    fd = _lock_fd(server_lock_file(database))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise DatabaseInUse(
            f"refused: a running vsearch server holds {database} (it keeps {server_lock_file(database)} locked); "
            "stop it first, or just restart it: `vsearch serve` upgrades the schema itself when it starts") from None
    return fd


def release(fd: int | None) -> None:
    """Give up a lock from hold_database or claim_database (closing the lock file releases its flock)."""
    if fd is not None:
        os.close(fd)
