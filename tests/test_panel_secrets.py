"""The panel's session id (Prolific SESSION_ID) resumes a participant, so it is kept only as a hash:
in no export, no database column and no access log; resuming with pid + session id still works."""

from __future__ import annotations

import hashlib
import sqlite3
from pathlib import Path

import httpx
import pytest
from alembic import command
from fastapi.testclient import TestClient

from server.api.main import create_app
from server.core import migrate
from server.core.db import Database
from server.core.logs import redact
from server.core.settings import Settings
from server.testing import ServerProcess

TOKEN = "panel-secrets-admin-token-0123"  # a served token has at least 24 characters
ADMIN = {"Authorization": f"Bearer {TOKEN}"}
PID, SESSION, STUDY = "5f0c1a2b9d", "se-4d5e6f7a8b", "st-77aa"


def app_on(path: Path):
    return create_app(Settings(database_url=f"sqlite:///{path}", admin_token=TOKEN,
                               data_dir=str(path.parent / "data"), joins_per_minute=100,
                               joins_per_client_per_minute=100))


def join(client, pid: str = PID, session: str | None = SESSION, **extra):
    body = {"pid": pid, **({"panel_session": session} if session else {}), **extra}
    return client.post("/api/studies/demo/participants", json=body)


def file_bytes(db: Path) -> bytes:
    """The database file and whatever WAL is beside it: where a plain value could linger."""
    return b"".join(p.read_bytes() for p in (db, Path(f"{db}-wal")) if p.exists())


def test_resume_with_pid_and_session_id_while_neither_export_nor_database_holds_it(tmp_path):
    db = tmp_path / "panel.db"
    with TestClient(app_on(db)) as client:
        first = join(client, panel_study=STUDY)
        assert first.status_code == 201
        again = join(client)  # another browser: no token, only the link's pid and session id
        assert again.status_code == 200 and again.json()["resumed"] and again.json()["token"] == first.json()["token"]
        stranger = join(client, session="se-guess")
        assert stranger.status_code == 201 and stranger.json()["participant_id"] != first.json()["participant_id"]
        exports = [client.get("/api/studies/demo/export", headers=ADMIN).text,
                   client.get("/api/studies/demo/export", params={"format": "codebook"}, headers=ADMIN).text]
        exports += [client.get("/api/studies/demo/export", params={"format": "csv", "table": t}, headers=ADMIN).text
                    for t in ("participants", "trials", "episodes", "steps", "events")]
        (row, _) = client.get("/api/studies/demo/export", params={"table": "participants"},
                              headers=ADMIN).json()["participants"]
        assert row["pid"] == PID and row["panel_study"] == STUDY  # the other panel ids are still exported
    for text in exports:
        assert SESSION not in text and "panel_session" not in text
    conn = sqlite3.connect(db)
    try:
        columns = [c[1] for c in conn.execute("PRAGMA table_info(participants)")]
        assert "panel_session_id" not in columns
        (stored,) = conn.execute("SELECT panel_session FROM participants WHERE pid = ?", (PID,)).fetchone()
        assert stored == hashlib.sha256(SESSION.encode()).hexdigest()
    finally:
        conn.close()
    assert SESSION.encode() not in file_bytes(db)


def test_the_upgrade_hashes_and_drops_plain_session_ids(tmp_path):
    """A database from before (plain SESSION_ID beside its hash, or alone) keeps only the hash after upgrading."""
    db = tmp_path / "old.db"
    with TestClient(app_on(db)) as client:
        assert join(client).status_code == 201
        assert join(client, pid="P-legacy", session=None).status_code == 201
    database = Database(f"sqlite:///{db}")
    with database.engine.begin() as conn:
        command.downgrade(migrate.config(conn), "0005_admin_sessions")
    database.dispose()
    conn = sqlite3.connect(db)
    with conn:  # as the older server stored them: in plain, and for the legacy row in plain only
        conn.execute("UPDATE participants SET panel_session_id = ? WHERE pid = ?", (SESSION, PID))
        conn.execute("UPDATE participants SET panel_session_id = 'se-legacy-1' WHERE pid = 'P-legacy'")
    conn.close()
    assert SESSION.encode() in file_bytes(db)

    with TestClient(app_on(db)) as client:  # the server upgrades the database as it starts
        assert join(client).json()["resumed"]
        legacy = join(client, pid="P-legacy", session="se-legacy-1")
        assert legacy.status_code == 200 and legacy.json()["resumed"]
    conn = sqlite3.connect(db)
    try:
        assert "panel_session_id" not in [c[1] for c in conn.execute("PRAGMA table_info(participants)")]
    finally:
        conn.close()
    data = file_bytes(db)
    assert SESSION.encode() not in data and b"se-legacy-1" not in data  # not even in freed pages


@pytest.mark.parametrize("line, hidden", [
    ("/play/demo?PROLIFIC_PID=AB12&STUDY_ID=S9&SESSION_ID=X7", ["AB12", "S9", "X7"]),
    ("/play/demo?pid=guest-1&x=2", ["guest-1"]),
    ("/play/mturk?workerId=W1&assignmentId=A1&hitId=H1&turkSubmitTo=keep", ["W1", "A1", "H1"]),
    ("/play/demo?%50ROLIFIC_PID=AB12;session_id=X7", ["AB12", "X7"]),
    ("/api/session/episode/view.png?seq=1&token=T0K", ["T0K"]),
])
def test_redact_hides_every_panel_id_and_token(line, hidden):
    out = redact(line)
    assert not [h for h in hidden if h in out] and "[redacted]" in out
    assert ("turkSubmitTo=keep" in out) == ("turkSubmitTo" in line) and ("x=2" in out) == ("x=2" in line)


def test_the_access_log_of_a_real_server_has_no_panel_id_after_a_prolific_join(tmp_path):
    log = tmp_path / "server.log"
    with ServerProcess(f"sqlite:///{tmp_path / 'log.db'}", admin_token=TOKEN, log_path=log,
                       access_log=True,
                       log_level="info") as server, httpx.Client(base_url=server.url, timeout=30) as http:
        link = f"/play/demo?PROLIFIC_PID={PID}&STUDY_ID={STUDY}&SESSION_ID={SESSION}"
        assert http.get(link).status_code == 200  # what the participant's browser asks for first
        query = {"PROLIFIC_PID": PID, "SESSION_ID": SESSION}
        first = http.post("/api/studies/demo/participants", params=query,
                          json={"pid": PID, "panel_session": SESSION, "panel_study": STUDY})
        assert first.status_code == 201
        again = http.post("/api/studies/demo/participants", json={"pid": PID, "panel_session": SESSION})
        assert again.status_code == 200 and again.json()["token"] == first.json()["token"]
    text = log.read_text()
    assert "GET /play/demo?PROLIFIC_PID=[redacted]&STUDY_ID=[redacted]&SESSION_ID=[redacted]" in text
    assert PID not in text and SESSION not in text and STUDY not in text
