"""Study controls (issue 11): decline, withdraw, comprehension, limits, conditions, capacity, statuses,
quality flags, and private trial levels that no public endpoint reveals."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from test_server_session import ADMIN, Recorder, _walk, complete_demo, counted_study, oracle_play

from server.api.main import create_app
from server.core.settings import Settings
from vsearch_core.envs.specs import STUDY_LEVEL_START

BASE = """
slug = "{slug}"
env = "gaussian"
grid = [5, 5]
n_examples = 0
{extra}
[trials]
count = 2
{trials}
"""


@pytest.fixture
def client(tmp_path):
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'controls.db'}", admin_token="test-admin",
                              joins_per_minute=100, joins_per_client_per_minute=100))
    with TestClient(app) as c:
        yield c


def make_study(client, slug, extra="", trials=""):
    r = client.post("/api/studies", json={"protocol": BASE.format(slug=slug, extra=extra, trials=trials)}, headers=ADMIN)
    assert r.status_code == 201, r.text
    return r.json()


def start(p: Recorder) -> dict:
    p.call("POST", "/api/session/consent")
    return p.call("POST", "/api/session/instructions").json()


def admin_rows(client, slug):
    return {r["pid"]: r for r in client.get("/api/admin/participants", params={"study": slug}, headers=ADMIN).json()}


def test_declining_consent_ends_with_the_no_consent_code(client):
    make_study(client, "dec", extra='decline_code = "NOCONS1"\ndecline_redirect_url = "https://panel.test/x?cc={code}"')
    p = Recorder(client, "P-dec", slug="dec")
    s = p.call("POST", "/api/session/decline").json()
    assert s["phase"] == "declined" and s["completion_code"] == "NOCONS1"
    assert s["redirect_url"] == "https://panel.test/x?cc=NOCONS1"
    assert p.call("POST", "/api/session/consent").json()["phase"] == "declined"  # no way back in
    assert p.call("POST", "/api/session/episode").status_code == 409
    assert admin_rows(client, "dec")["P-dec"]["status"] == "declined"


@pytest.mark.parametrize("mode", ["delete", "mark"])
def test_withdrawing_mid_trial_deletes_or_marks_the_data(client, mode):
    make_study(client, f"wd-{mode}", extra=f'withdraw = "{mode}"\nwithdraw_code = "WD1"')
    p = Recorder(client, "P-wd", slug=f"wd-{mode}")
    start(p)
    p.call("POST", "/api/session/episode")
    p.step("UP")
    p.call("POST", "/api/session/events", json={"events": [{"type": "blur", "client_ts": 1.0}]})
    s = p.call("POST", "/api/session/withdraw").json()
    assert s["phase"] == "withdrawn" and s["completion_code"] == "WD1"
    assert p.call("POST", "/api/session/steps", json={"seq": 2, "action": "UP"}).status_code == 409
    assert p.state()["phase"] == "withdrawn"  # a reload shows the code again
    export = client.get(f"/api/studies/wd-{mode}/export", headers=ADMIN).json()
    (row,) = export["participants"]
    assert row["status"] == "withdrawn" and row["withdrawn_at"]
    kept = (len(export["episodes"]), len(export["steps"]), len(export["events"]))
    assert kept == ((0, 0, 0) if mode == "delete" else (1, 1, 1))
    # and they hold no place: the counts and the human rows leave them out
    study = {s["slug"]: s for s in client.get("/api/studies", headers=ADMIN).json()}[f"wd-{mode}"]
    assert study["withdrawn"] == 1 and study["counting"] == 0


def test_a_failed_comprehension_check_loops_back_to_the_instructions(client):
    extra = '[[comprehension]]\nid = "space"\ntext = "Space?"\noptions = ["moves", "marks"]\nanswer = "marks"'
    text = BASE.format(slug="cmp", extra="", trials="") + "\n" + extra
    assert client.post("/api/studies", json={"protocol": text}, headers=ADMIN).status_code == 201
    public = client.get("/api/studies/cmp").json()
    assert public["comprehension"] == [{"id": "space", "text": "Space?", "options": ["moves", "marks"]}]
    assert "answer" not in json.dumps(public)
    p = Recorder(client, "P-cmp", slug="cmp")
    assert start(p)["phase"] == "comprehension"
    assert p.call("POST", "/api/session/comprehension", json={"answers": {}}).status_code == 422
    wrong = p.call("POST", "/api/session/comprehension", json={"answers": {"space": "moves"}}).json()
    assert wrong["phase"] == "instructions" and wrong["comprehension_failed"] and wrong["comprehension_attempts"] == 1
    assert p.call("POST", "/api/session/instructions").json()["phase"] == "comprehension"
    right = p.call("POST", "/api/session/comprehension", json={"answers": {"space": "marks"}}).json()
    assert right["phase"] == "trials" and not right["comprehension_failed"] and right["comprehension_attempts"] == 2
    (row,) = client.get("/api/studies/cmp/export", headers=ADMIN).json()["participants"]
    assert row["comprehension_attempts"] == 2


def test_step_limit_truncates_a_trial(client):
    make_study(client, "steps", trials="step_limit = 3")
    p = Recorder(client, "P-lim", slug="steps")
    start(p)
    e = p.call("POST", "/api/session/episode").json()
    assert e["step_limit"] == 3
    answers = [p.step(a).json() for a in ("UP", "DOWN", "UP")]
    assert answers[-1]["done"] and answers[-1]["truncated"] and not answers[-1]["terminated"]
    assert p.call("POST", "/api/session/steps", json={"seq": 4, "action": "UP"}).status_code == 409
    assert p.call("POST", "/api/session/next").json()["trial_index"] == 1


def test_time_limit_ends_a_trial(client, monkeypatch):
    from server.core import models

    make_study(client, "clock", trials="time_limit_s = 60")
    p = Recorder(client, "P-clock", slug="clock")
    start(p)
    e = p.call("POST", "/api/session/episode").json()
    assert 59 <= e["time_left_s"] <= 60
    assert p.call("POST", "/api/session/expire").status_code == 409  # time is not up yet
    later = models.utcnow()
    import datetime as dt
    monkeypatch.setattr(models, "utcnow", lambda: later + dt.timedelta(seconds=61))
    assert p.step("UP").status_code == 409  # past the limit: the trial ends instead of stepping
    s = p.state()["episode"]
    assert s["done"] and s["truncated"] and s["target_cells"] is None  # reveal = "never", the default
    again = p.call("POST", "/api/session/expire").json()
    assert again["done"] and again["episode_id"] == e["episode_id"]


def test_balanced_assignment_over_twenty_participants(client):
    make_study(client, "cond", extra='[[conditions]]\nname = "aid"\nvisited_aid = true\n'
                                     '[[conditions]]\nname = "plain"\nvisited_aid = false')
    aids = []
    for i in range(20):
        p = Recorder(client, f"P-c{i}", slug="cond")
        start(p)
        aids.append(p.call("POST", "/api/session/episode").json()["visited"] is not None)
    rows = admin_rows(client, "cond")
    conditions = [r["condition"] for r in rows.values()]
    assert conditions.count("aid") == 10 and conditions.count("plain") == 10
    assert sum(aids) == 10  # the aid follows the condition
    assert all((rows[f"P-c{i}"]["condition"] == "aid") == aids[i] for i in range(20))


def test_full_and_closed_studies_take_no_one_new(client):
    make_study(client, "cap", extra="max_participants = 2")
    first = Recorder(client, "P-1", slug="cap")
    second = Recorder(client, "P-2", slug="cap")
    late = Recorder(client, "P-late", slug="cap")  # joins hold no place: consent takes one
    assert first.call("POST", "/api/session/consent").status_code == 200
    assert second.call("POST", "/api/session/consent").status_code == 200
    refused = late.call("POST", "/api/session/consent")
    assert refused.status_code == 409 and "full" in refused.json()["detail"]
    assert late.state()["phase"] == "consent"
    full = client.post("/api/studies/cap/participants", json={"pid": "P-3"})
    assert full.status_code == 409 and "full" in full.json()["detail"]
    assert client.get("/api/studies/cap").json()["open"] is False
    # the ones already in can come back
    back = client.post("/api/studies/cap/participants", json={"pid": "P-1", "token": first.joined["token"]})
    assert back.status_code == 200
    make_study(client, "shut")
    assert client.post("/api/admin/studies/shut/state", json={"state": "closed"}, headers=ADMIN).json()["state"] == "closed"
    closed = client.post("/api/studies/shut/participants", json={"pid": "P-x"})
    assert closed.status_code == 409 and "closed" in closed.json()["detail"]
    client.post("/api/admin/studies/shut/state", json={"state": "open"}, headers=ADMIN)
    assert client.post("/api/studies/shut/participants", json={"pid": "P-x"}).status_code == 201
    assert client.post("/api/admin/studies/shut/state", json={"state": "open"}).status_code == 401


def test_panel_ids_are_stored(client):
    make_study(client, "panel")
    r = client.post("/api/studies/panel/participants", json={
        "pid": "5f1a", "panel_session": "sess9", "panel_study": "study7", "assignment_id": "A1", "hit_id": "H1"})
    assert r.status_code == 201
    (row,) = client.get("/api/studies/panel/export", headers=ADMIN).json()["participants"]
    assert (row["pid"], row["panel_study"], row["panel_assignment"], row["panel_hit"]) == ("5f1a", "study7", "A1", "H1")
    assert "panel_session_id" not in row  # the session id resumes the participant: only its hash is kept


def test_excluding_a_participant_changes_the_human_row_and_flags_scripts(client):
    slug = counted_study(client)
    people = []
    for pid in ("P-a", "P-b"):
        p = Recorder(client, pid, slug=slug)
        complete_demo(client, p)
        p.call("POST", "/api/session/questionnaire", json={"answers": {}})
        people.append(p)

    def human():
        rows = [r for r in client.get("/api/results").json()["rows"] if r["kind"] == "human"]
        return rows[0]["runs"] if rows else 0

    assert human() == 2
    rows = admin_rows(client, slug)
    # an API script: oracle paths, no browser events
    assert "no browser events" in rows["P-a"]["flags"]
    first = next(e for e in client.get(f"/api/studies/{slug}/export", headers=ADMIN).json()["episodes"]
                 if e["participant_id"] == rows["P-a"]["participant_id"] and e["kind"] == "trial" and e["index"] == 0)
    oracle_like = first["steps"] <= 1.25 * first["shortest"]
    assert any(f.startswith("oracle-like") for f in rows["P-a"]["flags"]) == oracle_like
    pid = rows["P-a"]["participant_id"]
    assert client.post(f"/api/admin/participants/{pid}/status", json={"status": "excluded"}, headers=ADMIN).status_code == 422
    out = client.post(f"/api/admin/participants/{pid}/status", json={"status": "excluded", "reason": "a script"},
                      headers=ADMIN).json()
    assert out["status"] == "excluded" and out["status_reason"] == "a script"
    assert human() == 1
    client.post(f"/api/admin/participants/{pid}/status", json={"status": "restored"}, headers=ADMIN)
    assert admin_rows(client, slug)["P-a"]["status"] == "complete" and human() == 2
    # deleting on request: the data go, and the row no longer counts
    gone = client.delete(f"/api/admin/participants/{pid}/data", headers=ADMIN).json()
    assert gone["deleted"]["episodes"] == 5 and human() == 1


def test_nothing_public_reveals_a_trial_level_or_its_targets(client):
    """From a participant's token and the public endpoints alone: no trial level, no targets before the end."""
    p = Recorder(client, "P-spy")
    start(p)
    while p.state()["phase"] == "practice":
        oracle_play(client, p)
        p.call("POST", "/api/session/next")
    e = p.call("POST", "/api/session/episode").json()
    secret = client.get(f"/api/admin/participants/{p.joined['participant_id']}/episode", headers=ADMIN).json()
    level = int(secret["level"])  # a string of digits: 64-bit ids do not survive a JS number
    assert level >= STUDY_LEVEL_START and e["kind"] == "trial"
    # another participant finishes the same study: their trial replays exist now
    other = Recorder(client, "P-done")
    complete_demo(client, other)
    done = other.call("POST", "/api/session/questionnaire", json={"answers": {}}).json()
    # (the demo is a preview study: its people are in no human row, so the admin's replay list names them)
    trial_replays = [r["id"] for r in client.get("/api/replays", params={"player": "human"}, headers=ADMIN).json()
                     if int(r["level"]) >= STUDY_LEVEL_START]
    assert trial_replays and not set(trial_replays) & set(done["replays"])
    public = [
        client.post("/api/episodes", json={"env": "gaussian", "level": level}),
        client.post("/api/episodes", json={"env": "gaussian", "level": level, "agent": "exhaustive"}),
        client.get("/api/replays/random?player=agent"),
        client.get("/api/results"),
        client.get("/api/evaluations"),
        client.get("/api/studies/demo"),
        *[client.get(f"/api/replays/{r}") for r in trial_replays],
        *[client.get(f"/api/replays/{r}/scene.png") for r in trial_replays],
        *[client.get(f"/api/replays/{r}", headers=p.headers) for r in trial_replays],
        client.get("/api/session", headers=p.headers),
        client.post("/api/session/episode", headers=p.headers),
    ]
    assert public[0].status_code == 403 and public[1].status_code == 403
    assert all(r.status_code == 404 for r in public[6:6 + 3 * len(trial_replays)])
    for r in public:
        assert r.status_code < 500
        text = r.text if "image" not in r.headers.get("content-type", "") else ""
        assert str(level) not in text
        if text.startswith(("{", "[")):
            sent = [v for path, v in _walk(r.json()) if path and path[-1] == "target_cells" and v]
            assert not sent, r.url
    # the admin sees them, and can compare agents on the study's levels
    assert client.get(f"/api/replays/{trial_replays[0]}", headers=ADMIN).status_code == 200
    assert client.post("/api/admin/studies/demo/evaluations", json={"agent": "exhaustive"}).status_code == 401
    queued = client.post("/api/admin/studies/demo/evaluations", json={"agent": "exhaustive", "runs": 1}, headers=ADMIN)
    assert queued.status_code == 202
    job = queued.json()["id"]
    assert client.get(f"/api/evaluations/{job}").status_code == 404  # the admin's, until published
    for _ in range(600):
        if client.get(f"/api/evaluations/{job}", headers=ADMIN).json()["status"] in ("done", "failed"):
            break
        import time
        time.sleep(0.1)
    compare = client.get("/api/admin/studies/demo/compare", headers=ADMIN).json()
    assert compare["evaluations"][0]["status"] == "done"
    assert all(len(lv["agents"]) == 1 for lv in compare["levels"])  # one run on every trial level
    source = f"evaluation {job} on study demo's levels"
    assert source not in client.get("/api/results").text
    # once published, the study's levels are public, and its agents stand beside its humans on /results
    client.post("/api/admin/studies/demo/publish", json={"published": True}, headers=ADMIN)
    assert client.get(f"/api/replays/{trial_replays[0]}").status_code == 200
    assert client.get(f"/api/evaluations/{job}").status_code == 200
    assert [r["agent"] for r in client.get("/api/results").json()["rows"] if r["source"] == source] == ["exhaustive"]
