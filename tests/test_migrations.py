"""Schema migrations: a database the release before migrations wrote upgrades with nothing lost,
the migrations at head match the models, a newer database is refused, and `vsearch db`.

The PostgreSQL cases start a throwaway server (tests/postgres_server.py) and are skipped, with
the reason, where one cannot start."""

from __future__ import annotations

import shutil
import sqlite3
import threading
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from fastapi.testclient import TestClient
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)
from sqlalchemy import Column, MetaData, String, Table, text

from server.api.main import create_app
from server.core import migrate
from server.core.db import Database
from server.core.models import Base
from server.core.settings import Settings
from vsearch_core.cli import main as vsearch

RELEASE_SQL = Path(__file__).parent / "data" / "release-32e42b9.sql"
ADMIN = {"Authorization": "Bearer test-admin"}
TABLES = ["server_config", "studies", "participants", "episodes", "steps", "events", "evaluations", "replays", "policies"]


def release_db(path: Path) -> str:
    """A copy of the database as the release at 32e42b9 wrote it (see tests/data/make_release_32e42b9.py)."""
    conn = sqlite3.connect(path)
    conn.executescript(RELEASE_SQL.read_text())
    conn.close()
    return f"sqlite:///{path}"


def rows(path: Path) -> dict[str, tuple[list[str], list[tuple]]]:
    conn = sqlite3.connect(path)
    try:
        out = {}
        for table in TABLES:
            cur = conn.execute(f"SELECT * FROM {table} ORDER BY 1")
            out[table] = ([d[0] for d in cur.description], cur.fetchall())
        return out
    finally:
        conn.close()


def test_release_database_upgrades_with_nothing_lost(tmp_path):
    path = tmp_path / "old.db"
    url = release_db(path)
    before = rows(path)
    counts = {t: len(r) for t, (_, r) in before.items()}
    assert counts["participants"] == 3 and counts["steps"] > 100 and counts["replays"] >= 6 and counts["events"] == 2
    db = Database(url)
    assert migrate.state(db.engine) == (None, True)  # written before migrations
    assert db.upgrade() == (None, migrate.head())
    db.dispose()
    after = rows(path)
    for table, (columns, old_rows) in before.items():
        new_columns, new_rows = after[table]
        keep = [new_columns.index(c) for c in columns]
        assert [tuple(r[i] for i in keep) for r in new_rows] == old_rows, table
    participants = dict(zip(after["participants"][0], zip(*after["participants"][1])))
    assert participants["events"] == (0, 0, 0) and participants["claimed_pid"] == (None, None, None)

    # the upgraded database serves: the finished participant's export, replays and human row
    app = create_app(Settings(database_url=url, admin_token="test-admin", data_dir=str(tmp_path / "data")))
    with TestClient(app) as client:
        export = client.get("/api/studies/demo/export", headers=ADMIN).json()
        assert len(export["steps"]) == sum(1 for r in before["steps"][1] if r[1] in {e["episode_id"] for e in export["episodes"]})
        assert {s["slug"]: s["completed"] for s in client.get("/api/studies", headers=ADMIN).json()}["demo"] == 1
        replay = before["replays"][1][0][0]
        assert client.get(f"/api/replays/{replay}").status_code == 200
        # and takes new participants, with the columns the upgrade added
        joined = client.post("/api/studies/demo/participants", json={"pid": "P004"})
        assert joined.status_code == 201
        assert client.post("/api/session/consent", headers={"X-Participant-Token": joined.json()["token"]}).status_code == 200


def test_database_that_added_columns_itself_upgrades(tmp_path):
    """Between 32e42b9 and migrations the server added missing columns at start-up (nullable, no index)."""
    path = tmp_path / "mid.db"
    url = release_db(path)
    conn = sqlite3.connect(path)
    conn.executescript("ALTER TABLE participants ADD COLUMN panel_session VARCHAR(64);"
                       "ALTER TABLE participants ADD COLUMN events INTEGER DEFAULT 0;"
                       "ALTER TABLE evaluations ADD COLUMN client VARCHAR(64);")
    conn.close()
    db = Database(url)
    assert db.upgrade()[1] == migrate.head()
    with db.engine.connect() as c:
        assert c.execute(text("SELECT count(*) FROM participants WHERE events = 0 AND claimed_pid IS NULL")).scalar() == 3
    db.dispose()


@pytest.fixture(params=["sqlite", "postgresql"])
def new_url(request, tmp_path):
    """An empty database on each backend."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'new.db'}"
    return new_database(request.getfixturevalue("postgres"))


def test_migrations_at_head_match_the_models(new_url):
    """A model change without a migration fails here (`vsearch db revision "what changed"` drafts one)."""
    db = Database(new_url)
    db.upgrade()
    with db.engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True, "compare_server_default": True})
        diff = compare_metadata(ctx, Base.metadata)
    db.dispose()
    assert diff == [], f"the models differ from the migrations at head: {diff}; write a migration"


def test_a_model_change_without_a_migration_is_caught(tmp_path):
    changed = MetaData()
    for table in Base.metadata.tables.values():
        table.to_metadata(changed)
    Table("participants", changed, Column("language", String(16)), extend_existing=True)
    db = Database(f"sqlite:///{tmp_path / 'new.db'}")
    db.upgrade()
    with db.engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), changed)
    db.dispose()
    assert [d[0] for d in diff] == ["add_column"] and diff[0][3].name == "language"


def test_newer_database_is_refused(tmp_path, capsys):
    url = f"sqlite:///{tmp_path / 'future.db'}"
    db = Database(url)
    db.upgrade()
    with db.engine.begin() as conn:
        conn.execute(text("UPDATE alembic_version SET version_num = '9999_from_the_future'"))
    with pytest.raises(migrate.DatabaseTooNew, match="9999_from_the_future"):
        db.upgrade()
    db.dispose()
    capsys.readouterr()
    assert vsearch(["serve", "--db", url, "--port", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "newer vsearch" in err and "9999_from_the_future" in err
    assert vsearch(["db", "upgrade", "--db", url]) == 2
    assert vsearch(["db", "current", "--db", url]) == 0
    assert "newer vsearch" in capsys.readouterr().out


def test_db_commands(tmp_path, capsys):
    url = release_db(tmp_path / "old.db")
    assert vsearch(["db", "current", "--db", url]) == 0
    assert capsys.readouterr().out.startswith("no revision: written before migrations")
    assert vsearch(["db", "upgrade", "--db", url]) == 0
    assert f"upgraded from no revision to {migrate.head()}" in capsys.readouterr().out
    assert vsearch(["db", "upgrade", "--db", url]) == 0
    assert "already at" in capsys.readouterr().out
    assert vsearch(["db", "current", "--db", url]) == 0
    assert capsys.readouterr().out.strip() == f"{migrate.head()} (head)"
    assert vsearch(["db", "history"]) == 0
    history = capsys.readouterr().out.splitlines()
    assert history[0].startswith("<base> -> 0001_baseline") and history[-1].startswith(
        f"{migrate.script().get_revision(migrate.head()).down_revision} -> {migrate.head()} (head)")
    assert vsearch(["db", "current", "--db", f"sqlite:///{tmp_path / 'missing.db'}"]) == 2
    assert "no database file" in capsys.readouterr().err
    assert not (tmp_path / "missing.db").exists()


def test_sqlite_synchronous_full_keeps_wal(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'full.db'}", sqlite_synchronous="FULL")
    with db.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 2  # FULL
    db.dispose()


def test_backup_while_the_server_writes(tmp_path, capsys):
    """An online copy taken during a burst of steps is consistent: every episode's step count matches its steps."""
    url = f"sqlite:///{tmp_path / 'live.db'}"
    app = create_app(Settings(database_url=url, admin_token="test-admin", create_demo=False))
    stop = threading.Event()
    with TestClient(app) as client:
        def play():
            while not stop.is_set():
                eid = client.post("/api/episodes", json={"env": "gaussian", "level": 3}).json()["id"]
                for seq in range(1, 30):
                    if stop.is_set():
                        return
                    client.post(f"/api/episodes/{eid}/steps", json={"seq": seq, "action": "UP" if seq % 2 else "DOWN"})

        player = threading.Thread(target=play)
        player.start()
        try:
            while _steps(tmp_path / "live.db") < 20:
                stop.wait(0.05)
            capsys.readouterr()
            assert vsearch(["db", "backup", str(tmp_path / "copy.db"), "--db", url]) == 0
            assert "a consistent copy" in capsys.readouterr().out
        finally:
            stop.set()
            player.join()
    copy = sqlite3.connect(tmp_path / "copy.db")
    assert copy.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    mismatched = copy.execute("SELECT count(*) FROM episodes e WHERE e.step != "
                              "(SELECT count(*) FROM steps s WHERE s.episode_id = e.id)").fetchone()[0]
    assert mismatched == 0 and copy.execute("SELECT count(*) FROM steps").fetchone()[0] >= 20
    assert copy.execute("SELECT version_num FROM alembic_version").fetchone()[0] == migrate.head()
    copy.close()
    assert vsearch(["db", "backup", str(tmp_path / "copy.db"), "--db", url]) == 2  # never overwrites


def _steps(path: Path) -> int:
    conn = sqlite3.connect(path)
    try:
        return conn.execute("SELECT count(*) FROM steps").fetchone()[0]
    finally:
        conn.close()


def test_db_revision_drafts_the_next_migration(tmp_path, monkeypatch, capsys):
    import shutil

    scratch = tmp_path / "migrations"
    shutil.copytree(migrate.MIGRATIONS, scratch, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(migrate, "MIGRATIONS", scratch)
    n, before = len(migrate.history()), migrate.head()
    assert vsearch(["db", "revision", "Participants: browser language"]) == 0
    drafted = scratch / "versions" / f"{n + 1:04d}_participants_browser_language.py"
    assert str(drafted) in capsys.readouterr().out
    source = drafted.read_text()
    assert f"down_revision = '{before}'" in source
    assert migrate.head() == drafted.stem  # the models match head, so the draft is empty
    assert "op." not in source.split("def upgrade")[1].split("def downgrade")[0]


def test_release_rows_upgrade_on_postgresql(tmp_path, postgres):
    """The release database's rows, copied into a PostgreSQL database with the release's schema
    and no alembic_version (as that release's create_all left it), survive the upgrade."""
    from sqlalchemy import select

    old = Database(release_db(tmp_path / "old.db"))
    url = new_database(postgres)
    pg = Database(url)
    migrate.upgrade(pg.engine, url, revision="0001_baseline")
    with pg.engine.begin() as conn:
        conn.execute(text("DROP TABLE alembic_version"))
    old_columns = {t: set(cols) for t, (cols, _) in rows(tmp_path / "old.db").items()}

    def snapshot(engine):
        out = {}
        with engine.connect() as conn:
            for table in Base.metadata.sorted_tables:
                if table.name not in old_columns:  # a table the release did not have yet
                    continue
                cols = [c for c in table.columns if c.name in old_columns[table.name]]
                out[table.name] = conn.execute(select(*cols).order_by(*table.primary_key.columns)).all()
        return out

    before = snapshot(old.engine)
    with pg.engine.begin() as conn:
        plain = MetaData()  # the old columns only, without the models' Python-side defaults
        for table in Base.metadata.sorted_tables:
            if table.name not in before:
                continue
            cols = [Column(c.name, c.type) for c in table.columns if c.name in old_columns[table.name]]
            if before[table.name]:
                conn.execute(Table(table.name, plain, *cols).insert(), [dict(zip([c.name for c in cols], r)) for r in before[table.name]])
        conn.execute(text("SELECT setval('studies_id_seq', (SELECT max(id) FROM studies))"))
    assert migrate.state(pg.engine) == (None, True)
    assert pg.upgrade() == (None, migrate.head())
    assert snapshot(pg.engine) == before
    with pg.engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True, "compare_server_default": True})
        assert compare_metadata(ctx, Base.metadata) == []
        assert conn.execute(text("SELECT count(*) FROM participants WHERE events = 0")).scalar() == 3
    pg.dispose()
    old.dispose()

    # and it serves, then backs up through pg_dump
    app = create_app(Settings(database_url=url, admin_token="test-admin", data_dir=str(tmp_path / "data")))
    with TestClient(app) as client:
        assert {s["slug"]: s["completed"] for s in client.get("/api/studies", headers=ADMIN).json()}["demo"] == 1
        assert client.post("/api/studies/demo/participants", json={"pid": "P004"}).status_code == 201
    if shutil.which("pg_dump"):
        assert vsearch(["db", "backup", str(tmp_path / "pg.dump"), "--db", url]) == 0
        assert (tmp_path / "pg.dump").read_bytes()[:5] == b"PGDMP"


def test_concurrent_upgrades_of_a_new_database(new_url):
    """Server processes starting together on a new database: one migrates, the others wait and find it done."""
    from concurrent.futures import ThreadPoolExecutor

    dbs = [Database(new_url) for _ in range(4)]
    with ThreadPoolExecutor(len(dbs)) as pool:
        results = list(pool.map(lambda db: db.upgrade(), dbs))
    assert sorted(results, key=str) == sorted([(None, migrate.head())] + [(migrate.head(), migrate.head())] * 3, key=str)
    for db in dbs:
        db.dispose()


def test_serve_refuses_bad_ports_and_databases_in_one_line(tmp_path, capsys):
    """A bad port, a port in use, an unsupported or unreachable database: one line each, exit 2, nothing served."""
    import socket

    url = f"sqlite:///{tmp_path / 'ok.db'}"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        cases = [
            (["--db", url, "--port", "99999"], "--port must be between 1 and 65535"),
            (["--db", url, "--port", str(busy)], f"cannot listen on 127.0.0.1:{busy}"),
            (["--db", "mysql://u@localhost/db"], "SQLite or PostgreSQL, not mysql"),
            (["--db", "postgresql://u:hunter2@127.0.0.1:1/db"], "cannot open the database postgresql://u:***@127.0.0.1:1/db"),
        ]
        for argv, words in cases:
            assert vsearch(["serve", *argv]) == 2, argv
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and words in err[0] and "hunter2" not in err[0], err
