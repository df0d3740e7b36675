"""A throwaway PostgreSQL server from Debian's packages for the tests: initdb in a temp dir,
listening on a unix socket only, stopped at the end. `why_not()` says why one cannot start."""

from __future__ import annotations

import contextlib
import glob
import os
import pwd
import shutil
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest


def _bin(name: str) -> str | None:
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return found[-1] if found else shutil.which(name)


def why_not() -> str | None:
    if _bin("initdb") is None or _bin("pg_ctl") is None:
        return "no PostgreSQL server binaries (Debian: apt-get install postgresql)"
    try:
        import psycopg  # noqa: F401
    except ImportError:
        return "no psycopg (pip install -e '.[postgres]')"
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root and there is no postgres user to run the server as"
    return None


@contextlib.contextmanager
def postgres_server(*, durable: bool = False) -> Iterator[str]:
    """Yields a SQLAlchemy URL prefix, `postgresql+psycopg://postgres@/{database}?host=...`.

    Tests run without fsync (nothing here must survive a power cut); `durable` keeps
    PostgreSQL's own defaults, as a benchmark against SQLite's must."""
    root = Path(tempfile.mkdtemp(prefix="vsearch-pg-"))
    as_user: list[str] = []
    if os.geteuid() == 0:  # initdb refuses root; run the server as the postgres user
        pw = pwd.getpwnam("postgres")
        os.chown(root, pw.pw_uid, pw.pw_gid)
        as_user = ["runuser", "-u", "postgres", "--"]
    data = root / "data"
    run = dict(check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        subprocess.run([*as_user, _bin("initdb"), "-D", str(data), "-U", "postgres", "-A", "trust", "--no-sync",
                        "-E", "UTF8"], **run)
        opts = f"-c listen_addresses='' -c unix_socket_directories={root} -c max_connections=300"
        if not durable:
            opts += " -c fsync=off -c full_page_writes=off"
        subprocess.run([*as_user, _bin("pg_ctl"), "-D", str(data), "-o", opts, "-l", str(root / "log"), "-w", "start"], **run)
        try:
            yield f"postgresql+psycopg://postgres@/{{database}}?host={root}"
        finally:
            subprocess.run([*as_user, _bin("pg_ctl"), "-D", str(data), "-m", "fast", "-w", "stop"], **run)
    finally:
        shutil.rmtree(root, ignore_errors=True)


def new_database(template: str) -> str:
    """A fresh, empty database on the server; its SQLAlchemy URL."""
    import psycopg

    name = f"t_{uuid.uuid4().hex[:12]}"
    host = template.split("host=", 1)[1]
    with psycopg.connect(dbname="postgres", user="postgres", host=host, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    return template.format(database=name)


@pytest.fixture(scope="module")
def postgres():
    """A throwaway server for a test module (its URL template); skips, saying why, where none can start."""
    reason = why_not()
    if reason:
        pytest.skip(f"PostgreSQL cannot start here: {reason}")
    with contextlib.ExitStack() as stack:
        try:
            template = stack.enter_context(postgres_server())
        except subprocess.CalledProcessError as err:
            pytest.skip(f"PostgreSQL did not start: {(err.stderr or b'').decode().strip().splitlines()[-1:]}")
        yield template
