"""The CLI against a live server's SQLite file loses no acknowledged step.

Once, `vsearch study list` run beside a server made the server's -wal and -shm files vanish:
the server went on answering 200, and after a kill -9 none of those steps were stored (on a
server started seconds before, the file was sometimes left malformed too). Here every reading
and maintenance command runs as its own process against the file of a real `vsearch serve`
(one worker and two, settled or just started), then 40 more steps are taken, the server is
killed with SIGKILL, and the file must hold all of them and pass SQLite's integrity check.
"""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)

from server.testing import REPO, ServerProcess

LEVEL = 1_000_000_042  # moving UP and DOWN in turn, its episode does not end within 41 steps
MORE = 40
# a light server: no agent processes to start on two busy cores
LIGHT = {"VSEARCH_AGENT_WORKERS": "0", "VSEARCH_AGENT_PREWARM": "false", "VSEARCH_REQUESTS_PER_SECOND": "0"}


def vsearch(*commands: list[str]) -> dict[str, subprocess.CompletedProcess]:
    """Each `vsearch ARGS` as a process of its own, as a lab runs them beside the server (all at once,
    which is quicker on two cores than one after the other, and no kinder to the server)."""
    procs = {" ".join(argv[:2]): subprocess.Popen([sys.executable, "-m", "vsearch_core.cli", *argv], cwd=REPO, text=True,
                                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE) for argv in commands}
    done = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        done[name] = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    return done


def step(url: str, episode: int, seq: int) -> httpx.Response:
    # a new connection per step, so that with two workers both take steps
    return httpx.post(f"{url}/api/episodes/{episode}/steps", json={"seq": seq, "action": "UP" if seq % 2 else "DOWN"},
                      timeout=30)


def stored(path: Path, episode: int) -> tuple[int, str]:
    """(steps of the episode in the file, PRAGMA integrity_check), read after the server is gone."""
    conn = sqlite3.connect(path)
    try:
        integrity = conn.execute("PRAGMA integrity_check").fetchone()[0]
        count = conn.execute("SELECT count(*) FROM steps WHERE episode_id = ?", (episode,)).fetchone()[0]
        return count, integrity
    except sqlite3.DatabaseError as err:  # "database disk image is malformed"
        return -1, str(err)
    finally:
        conn.close()


@pytest.mark.parametrize("age", ["settled", "young"])
@pytest.mark.parametrize("workers", [1, 2])
def test_cli_beside_a_live_server_loses_no_acknowledged_step(tmp_path, workers, age):
    path = tmp_path / "live.db"
    url = f"sqlite:///{path}"
    server = ServerProcess(url, admin_token="live-admin-token-of-24-chars-or-more", workers=workers, extra_env=LIGHT,
                           log_path=tmp_path / "server.log").start()
    try:
        episode = httpx.post(server.url + "/api/episodes", json={"env": "gaussian", "level": LEVEL}, timeout=30).json()["id"]
        assert step(server.url, episode, 1).status_code == 200
        first = 1
        if age == "settled":  # a server that has served a while, not one that has just started
            time.sleep(2)
            for seq in range(2, 12):
                assert step(server.url, episode, seq).status_code == 200
            first = 11

        ran = vsearch(["study", "list", "--db", url], ["study", "export", "demo", "--db", url], ["db", "current", "--db", url],
                      ["db", "history"],  # reads the migrations only, no database
                      ["db", "backup", str(tmp_path / "copy.db"), "--db", url], ["db", "upgrade", "--db", url])
        wal_left = Path(f"{path}-wal").exists() and Path(f"{path}-shm").exists()

        answers = [step(server.url, episode, seq).status_code for seq in range(first + 1, first + 1 + MORE)]
    finally:
        server.kill()
    count, integrity = stored(path, episode)
    acknowledged = answers.count(200)
    print(f"{workers} worker(s), {age} server: {acknowledged} of {MORE} steps acknowledged "
          f"(answers {sorted(set(answers))}), {count - first if count >= 0 else 'none readable'} stored, "
          f"integrity {integrity!r}, -wal and -shm kept: {wal_left}")

    assert (acknowledged, count - first, integrity) == (MORE, MORE, "ok")
    assert wal_left, "the server's -wal or -shm file vanished while the CLI ran"
    for name in ("study list", "study export", "db current", "db history", "db backup"):
        assert ran[name].returncode == 0, (name, ran[name].stderr)
    assert "demo" in ran["study list"].stdout and json.loads(ran["study export"].stdout)
    upgrade = ran["db upgrade"]
    assert upgrade.returncode == 2 and "running vsearch server" in upgrade.stderr, upgrade.stderr
    assert len(upgrade.stderr.strip().splitlines()) == 1, upgrade.stderr
    copy = sqlite3.connect(tmp_path / "copy.db")
    try:
        assert copy.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert copy.execute("SELECT count(*) FROM steps WHERE episode_id = ?", (episode,)).fetchone()[0] == first
    finally:
        copy.close()


def test_a_migration_beside_open_connections_keeps_their_locks(tmp_path):
    """The cause, without a server: a migration in a process whose connections are open (a server's,
    at its start) must not drop their locks, or the next process to close a connection deletes the WAL."""
    from server.core.db import Database

    path = tmp_path / "x.db"
    db = Database(f"sqlite:///{path}")
    try:
        db.upgrade()
        with db.engine.connect() as conn:  # stays open in the pool, as a server's connections do
            conn.exec_driver_sql("SELECT 1")
        db.upgrade()  # at head: only the lock and a look at the revision
        code = f"import sqlite3; c = sqlite3.connect({str(path)!r}); c.execute('SELECT count(*) FROM steps'); c.close()"
        subprocess.run([sys.executable, "-c", code], check=True, timeout=30)
        assert Path(f"{path}-wal").exists(), "another process's close took this process's WAL away"
    finally:
        db.dispose()


def test_upgrade_refuses_a_held_database_and_reading_commands_never_migrate(tmp_path, capsys):
    from server.core import migrate
    from server.core.db import Database, hold_database, release
    from vsearch_core.cli import main

    path = tmp_path / "old.db"
    url = f"sqlite:///{path}"
    db = Database(url)
    migrate.upgrade(db.engine, url, revision=migrate.BASELINE)  # a database an older vsearch left
    db.dispose()
    capsys.readouterr()
    assert main(["study", "list", "--db", url]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"at schema revision {migrate.BASELINE}, older than this vsearch's {migrate.head()}" in err
    assert main(["db", "current", "--db", url]) == 0
    assert capsys.readouterr().out.startswith(f"{migrate.BASELINE} (behind head")

    held = hold_database(url)  # as a running server does
    try:
        assert main(["db", "upgrade", "--db", url]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "refused: a running vsearch server holds" in err
    finally:
        release(held)
    assert main(["db", "current", "--db", url]) == 0 and capsys.readouterr().out.startswith(migrate.BASELINE)
    assert main(["db", "upgrade", "--db", url]) == 0  # the server gone, it upgrades
    assert f"upgraded from {migrate.BASELINE} to {migrate.head()}" in capsys.readouterr().out
    assert main(["study", "list", "--db", url]) == 0


def test_a_server_starting_during_an_upgrade_waits_for_it(tmp_path):
    import threading

    from server.core.db import claim_database, hold_database, release

    url = f"sqlite:///{tmp_path / 'x.db'}"
    claim = claim_database(url)
    got = []
    starting = threading.Thread(target=lambda: got.append(hold_database(url)))
    starting.start()
    starting.join(0.3)
    assert not got  # still waiting for the upgrade
    release(claim)
    starting.join(5)
    assert got and got[0] is not None
    release(got[0])


@pytest.fixture(params=["sqlite", "postgresql"])
def new_url(request, tmp_path):
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'new.db'}"
    return new_database(request.getfixturevalue("postgres"))


def test_reading_commands_open_the_database_read_only(new_url, capsys):
    from sqlalchemy import text
    from sqlalchemy.exc import DBAPIError

    from server.core.db import Database
    from vsearch_core.cli import main

    db = Database(new_url)
    db.upgrade()
    db.dispose()
    reader = Database(new_url, read_only=True)
    try:
        with reader.engine.connect() as conn:
            assert conn.execute(text("SELECT count(*) FROM studies")).scalar() == 0
            with pytest.raises(DBAPIError, match="read-only|readonly"):
                conn.execute(text("DELETE FROM studies"))
        with pytest.raises(RuntimeError, match="read-only"):
            reader.upgrade()
    finally:
        reader.dispose()
    assert main(["study", "list", "--db", new_url]) == 0
    assert "no studies in" in capsys.readouterr().err
