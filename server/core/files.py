"""Files the server creates for itself (database, data folder, token file): owner-only."""

from __future__ import annotations

import logging
import os
import stat
from pathlib import Path

from sqlalchemy.engine import make_url

log = logging.getLogger("vsearch.server")


def private_dir(path: Path) -> Path:
    """`path` and any missing parents, created readable by the owner only (0700)."""
    path = Path(path)
    missing = []
    p = path
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        try:
            d.mkdir(mode=0o700)
        except FileExistsError:  # another worker made it first
            pass
    return path


def tighten(path: Path) -> None:
    """Drop group and other permissions of a file or folder this process owns."""
    try:
        st = path.stat()
    except FileNotFoundError:
        return
    if st.st_uid == os.getuid() and st.st_mode & 0o077:
        os.chmod(path, stat.S_IMODE(st.st_mode) & 0o700)
        log.warning("made %s readable by its owner only (it was mode %o)", path, stat.S_IMODE(st.st_mode))


def private_sqlite_file(url: str) -> None:
    """Create an SQLite database file owner-only (0600) before SQLite opens it, or tighten an existing one.

    SQLite gives its -wal and -shm files the database file's permissions.
    """
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite" or not parsed.database or parsed.database == ":memory:" \
            or parsed.database.startswith("file:"):
        return
    path = Path(parsed.database)
    if path.parent != Path(""):
        private_dir(path.parent) if not path.parent.exists() else None
    try:
        # the one open of a database file outside SQLite, and a harmless one: O_EXCL makes it a new
        # file, which no connection can have locked (closing an existing one's descriptor would drop
        # this process's SQLite locks on it; see server.core.db)
        os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
    except FileExistsError:
        for p in (path, Path(f"{path}-wal"), Path(f"{path}-shm")):
            tighten(p)


def write_private(path: Path, text: str) -> Path:
    """Write `text` to a file readable by its owner only (0600), replacing any older one."""
    path = Path(path)
    private_dir(path.parent)
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    tmp.replace(path)
    return path
