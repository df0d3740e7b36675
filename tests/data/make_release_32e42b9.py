"""How tests/data/release-32e42b9.sql was made: a database written by the release before migrations.

    mkdir /tmp/oldrel && git archive 32e42b9 server studies vsearch_core webui tests | tar -x -C /tmp/oldrel
    python tests/data/make_release_32e42b9.py /tmp/oldrel /tmp/old.db
    sqlite3 /tmp/old.db .dump > tests/data/release-32e42b9.sql

It plays the old release's own API: P001 finishes the demo study (practice, trials, browser
events, questionnaire), P002 stops after one practice episode, P003 after consent; one API
episode is left after three steps and one is played by the random baseline (a replay).
"""

import sys

root, out = sys.argv[1], sys.argv[2]
sys.path[:0] = [root, f"{root}/tests"]

from fastapi.testclient import TestClient  # noqa: E402
from test_server_session import Recorder, complete_demo, oracle_play  # noqa: E402  (the old release's helpers)

from server.api.main import create_app  # noqa: E402
from server.core.settings import Settings  # noqa: E402

app = create_app(Settings(database_url=f"sqlite:///{out}", admin_token="test-admin", data_dir=f"{out}.data"))
with TestClient(app) as client:
    p = Recorder(client, "P001")
    complete_demo(client, p)
    p.call("POST", "/api/session/events", json={"events": [
        {"type": "focus", "client_ts": 1.0}, {"type": "keydown", "client_ts": 2.0, "detail": {"key": "ArrowUp"}}]})
    done = p.call("POST", "/api/session/questionnaire", json={"answers": {"difficulty": "2", "strategy": "blue first"}}).json()
    assert done["phase"] == "complete", done
    q = Recorder(client, "P002")
    q.call("POST", "/api/session/consent")
    q.call("POST", "/api/session/instructions")
    oracle_play(client, q)
    Recorder(client, "P003").call("POST", "/api/session/consent")
    eid = client.post("/api/episodes", json={"env": "gaussian", "level": 7}).json()["id"]
    for seq, action in enumerate(["UP", "LEFT", "DOWN"], 1):
        client.post(f"/api/episodes/{eid}/steps", json={"seq": seq, "action": action})
    assert client.post("/api/episodes", json={"env": "gaussian", "level": 8, "agent": "random"}).status_code == 201
print("written", out)
