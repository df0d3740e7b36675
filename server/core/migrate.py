"""Schema migrations (Alembic, configured here, no alembic.ini): upgrade, current, history.

A database is in one of four states when the server opens it:
- empty: the tables are created from the migrations, up to head;
- created before migrations (the release at 32e42b9 or a later one before Alembic): it has the
  tables but no alembic_version table; it is stamped at the baseline, 0001, and upgraded, and
  0002 adds only the columns it lacks;
- at a known revision: upgraded to head (nothing to do when it is there);
- at a revision this vsearch does not know: a newer vsearch wrote it, and `DatabaseTooNew`
  is raised before anything is changed.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from alembic.script.revision import RevisionError
from alembic.util import CommandError
from sqlalchemy import inspect, text
from sqlalchemy.engine import Connection, Engine
from sqlalchemy.exc import IntegrityError, OperationalError

from server.core.dblocks import fcntl, sqlite_file, writer_lock_file

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
BASELINE = "0001_baseline"
_PG_LOCK = 0x76736561726368  # "vsearch"


class DatabaseTooNew(RuntimeError):
    """The database is at a revision this vsearch does not have."""


def config(connection: Connection | None = None) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.set_main_option("file_template", "%%(rev)s")  # revision ids are NNNN_slug already
    cfg.attributes["connection"] = connection
    return cfg


def script() -> ScriptDirectory:
    return ScriptDirectory.from_config(config())


def head() -> str:
    return script().get_current_head()


def current(engine: Engine) -> str | None:
    """The database's revision; None without an alembic_version table (empty or pre-migration)."""
    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def state(engine: Engine) -> tuple[str | None, bool]:
    """(revision, has the server's tables)."""
    with engine.connect() as conn:
        revision = MigrationContext.configure(conn).get_current_revision()
        tables = inspect(conn).has_table("studies")
    return revision, tables


def check_not_newer(engine: Engine, url: str) -> str | None:
    revision = current(engine)
    if revision is not None:
        try:
            script().get_revision(revision)
        except (CommandError, RevisionError):  # an id this vsearch's migrations do not have
            raise DatabaseTooNew(
                f"the database {url} is at schema revision {revision}, which this vsearch does not know "
                f"(its newest is {head()}): a newer vsearch wrote it; upgrade vsearch instead") from None
    return revision


@contextlib.contextmanager
def _migration_lock(engine: Engine) -> Iterator[None]:
    """One migrating process at a time: an advisory lock on PostgreSQL, on SQLite an flock of the
    writers' lock file beside the database (`<db>-writer.lock`).

    pysqlite runs DDL outside transactions, so two processes starting on a new file could
    otherwise interleave their CREATE TABLEs. Never the database file itself: closing a
    descriptor of it would drop SQLite's fcntl locks of this process's open connections
    (see server.core.db), and another process could then delete the WAL under them.
    """
    if engine.url.get_backend_name() == "postgresql":  # a session-level advisory lock, held on its own connection
        with engine.connect() as conn:
            conn.execute(text("SELECT pg_advisory_lock(:key)"), {"key": _PG_LOCK})
            conn.commit()
            try:
                yield
            finally:
                conn.execute(text("SELECT pg_advisory_unlock(:key)"), {"key": _PG_LOCK})
                conn.commit()
        return
    database = sqlite_file(engine.url)
    if database is None or fcntl is None:
        yield
        return
    fd = os.open(writer_lock_file(database), os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the flock


def upgrade(engine: Engine, url: str = "", revision: str = "head") -> tuple[str | None, str]:
    """Bring the database to `revision`; returns (revision before, revision after)."""
    for attempt in range(3):
        try:
            with _migration_lock(engine):
                return _upgrade(engine, url, revision)
        except (OperationalError, IntegrityError):  # another server process migrated it at the same moment
            if attempt == 2:
                raise
    raise AssertionError("unreachable")


def _upgrade(engine: Engine, url: str, revision: str) -> tuple[str | None, str]:
    before = check_not_newer(engine, url)
    target = head() if revision == "head" else revision
    if before == target:
        return before, target
    with engine.begin() as conn:
        if before is None and inspect(conn).has_table("studies"):
            command.stamp(config(conn), BASELINE)  # written before migrations: the baseline
        command.upgrade(config(conn), revision)
    return before, current(engine)


def new_revision(message: str) -> Path:
    """Write the next revision, autogenerated from the models' difference to head (to be read and edited).

    Compared against a scratch SQLite database built from the migrations; PostgreSQL-only
    details need a hand edit.
    """
    import re
    import tempfile

    from sqlalchemy import create_engine

    slug = re.sub(r"[^a-z0-9]+", "_", message.lower()).strip("_")[:40] or "change"
    rev_id = f"{len(history()) + 1:04d}_{slug}"
    with tempfile.TemporaryDirectory() as scratch:
        engine = create_engine(f"sqlite:///{scratch}/head.db")
        upgrade(engine)
        with engine.begin() as conn:
            script_ = command.revision(config(conn), message=message, autogenerate=True, rev_id=rev_id)
        engine.dispose()
    return Path(script_.path)


def history() -> list[tuple[str, str | None, str]]:
    """(revision, down revision, first line of its message), oldest first."""
    revs = list(script().walk_revisions())
    return [(r.revision, r.down_revision, (r.doc or "").strip().splitlines()[0]) for r in reversed(revs)]
