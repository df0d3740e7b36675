"""The participant flow of the demo study, resumption, validation, and the no-leak guarantee."""

from __future__ import annotations

import itertools
import json

import pytest
from fastapi.testclient import TestClient

from server.api.main import create_app
from server.core.settings import Settings
from studies import PROTOCOLS_DIR
from vsearch_core.envs.specs import STUDY_LEVEL_START

ADMIN = {"Authorization": "Bearer test-admin"}
SECRET_KEYS = {"level", "target_cells", "targets_at", "order_seed", "trial_order"}


@pytest.fixture
def client(tmp_path):
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'study.db'}", admin_token="test-admin"))
    with TestClient(app) as c:
        yield c


def counted_study(client: TestClient, slug: str = "counted") -> str:
    """The demo protocol as a study that counts toward the human rows (the demo itself is a preview)."""
    text = (PROTOCOLS_DIR / "demo.toml").read_text().replace('slug = "demo"', f'slug = "{slug}"')
    r = client.post("/api/studies", json={"protocol": text.replace("preview = true", "preview = false")}, headers=ADMIN)
    assert r.status_code == 201, r.text
    return slug


def trial_levels(client: TestClient, slug: str) -> set[int]:
    export = client.get(f"/api/studies/{slug}/export", params={"table": "participants"}, headers=ADMIN).json()
    return {int(level) for row in export["participants"] for level in row["trial_order"]}  # JSON: strings


class Recorder:
    """A participant's client that keeps every response it got, for the leak checks."""

    def __init__(self, client: TestClient, pid: str, slug: str = "demo", **proof):
        self.client = client
        self.seen: list[tuple[str, object]] = []
        r = self.call("POST", f"/api/studies/{slug}/participants", json={"pid": pid, **proof})
        self.joined = r.json()
        self.headers = {"X-Participant-Token": self.joined["token"]}
        self.seq = 0

    def call(self, method: str, url: str, **kw):
        r = self.client.request(method, url, headers=getattr(self, "headers", None), **kw)
        self.seen.append((url, r))
        return r

    def state(self) -> dict:
        return self.call("GET", "/api/session").json()

    def step(self, action: str):
        self.seq += 1
        return self.call("POST", "/api/session/steps", json={"seq": self.seq, "action": action, "client_ts": self.seq * 100.0})


def oracle_play(client: TestClient, p: Recorder) -> dict:
    """Walk to every target using the admin oracle and indicate; returns the last step answer."""
    episode = p.call("POST", "/api/session/episode").json()
    p.seq = episode["step"]
    secret = client.get(f"/api/admin/participants/{p.joined['participant_id']}/episode", headers=ADMIN).json()
    pos, last = episode["position"], None
    for r, c in secret["target_cells"]:
        if last is not None and last["done"]:
            break  # a cell with two targets ended the episode early
        while pos != [r, c]:
            action = "DOWN" if pos[0] < r else "UP" if pos[0] > r else "RIGHT" if pos[1] < c else "LEFT"
            answer = p.step(action)
            assert answer.status_code == 200, answer.text
            last = answer.json()
            pos = last["position"]
        if last is None or not last["done"]:
            last = p.step("INDICATE").json()
    assert last["done"] and last["terminated"]
    if episode["kind"] == "practice" or last["target_cells"] is not None:  # a trial's only with reveal = "trial"
        assert sorted(last["target_cells"]) == sorted(secret["target_cells"])
    return last


def complete_demo(client: TestClient, p: Recorder) -> dict:
    assert p.call("POST", "/api/session/consent").json()["phase"] == "instructions"
    s = p.call("POST", "/api/session/instructions").json()
    assert s["phase"] == "practice" and s["n_practice"] == 2 and s["n_trials"] == 3
    while s["phase"] in ("practice", "trials"):
        assert p.call("GET", "/api/session/episode/scene.png").status_code == 409  # not before the episode is over
        oracle_play(client, p)
        scene = p.call("GET", "/api/session/episode/scene.png")
        if s["phase"] == "practice":
            assert scene.content[:4] == b"\x89PNG"
        else:  # the demo keeps the default, reveal = "never": no trial's targets, not even at its end
            assert scene.status_code == 409
        s = p.call("POST", "/api/session/next").json()
    assert s["phase"] == "questionnaire"
    return s


def test_demo_study_exists_and_is_public(client):
    s = client.get("/api/studies/demo").json()
    assert s["env"] == "gaussian" and s["n_trials"] == 3 and s["n_practice"] == 2 and not s["visited_aid"]
    assert "level" not in json.dumps(s) and s["questionnaire"][0]["kind"] == "likert"
    png = client.get("/api/studies/demo/examples/0.png")
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
    assert client.get(f"/api/studies/demo/examples/{s['n_examples']}.png").status_code == 404
    assert client.get("/api/studies/nope").status_code == 404


def test_demo_is_a_preview_whose_data_never_count(client):
    p = Recorder(client, "P-preview")
    complete_demo(client, p)
    done = p.call("POST", "/api/session/questionnaire", json={"answers": {}}).json()
    assert done["phase"] == "complete" and len(done["replays"]) == 2  # practice only: trial levels stay private
    assert not [r for r in client.get("/api/results").json()["rows"] if r["kind"] == "human"]
    (row,) = client.get("/api/admin/participants", params={"study": "demo"}, headers=ADMIN).json()
    assert row["status"] == "preview"
    demo = {s["slug"]: s for s in client.get("/api/studies", headers=ADMIN).json()}["demo"]
    assert demo["preview"] and demo["completed"] == 1 and demo["counting"] == 0


def test_full_flow_completes_with_code_and_human_row(client):
    slug = counted_study(client)
    p = Recorder(client, "P001", slug=slug)
    assert p.joined["resumed"] is False
    complete_demo(client, p)
    bad = p.call("POST", "/api/session/questionnaire", json={"answers": {"difficulty": "7 impossible"}})
    assert bad.status_code == 422
    unknown = p.call("POST", "/api/session/questionnaire", json={"answers": {"nope": "x"}})
    assert unknown.status_code == 422
    done = p.call("POST", "/api/session/questionnaire", json={"answers": {"difficulty": "2", "strategy": "blue first"}}).json()
    assert done["phase"] == "complete" and done["completion_code"] == "VSDEMO" and len(done["replays"]) == 2
    replay = client.get(f"/api/replays/{done['replays'][-1]}").json()
    assert replay["player"] == "human" and replay["agent"] == p.joined["participant_id"]
    rows = [r for r in client.get("/api/results").json()["rows"] if r["kind"] == "human"]
    assert len(rows) == 1 and rows[0]["runs"] == 1 and rows[0]["episodes"] == 3 and rows[0]["success"]["mean"] == 1.0
    assert rows[0]["source"] == f"study {slug}"
    # every key press is stored, with the client's timestamps
    steps = client.get(f"/api/studies/{slug}/export", params={"table": "steps"}, headers=ADMIN).json()["steps"]
    step_calls = sum(1 for url, r in p.seen if url == "/api/session/steps")
    assert len(steps) == step_calls and all(s["client_ts"] for s in steps)
    csv = client.get(f"/api/studies/{slug}/export", params={"format": "csv", "table": "episodes"}, headers=ADMIN).text
    assert csv.splitlines()[0].startswith("episode_id,participant_id,kind") and len(csv.splitlines()) == 6
    levels = {e["level"] for e in client.get(f"/api/studies/{slug}/export", headers=ADMIN).json()["episodes"]
              if e["kind"] == "trial"}
    # 64-bit ids, exact as strings of digits in the JSON export
    assert len(levels) == 3 and all(isinstance(level, str) and int(level) >= STUDY_LEVEL_START for level in levels)
    listed = client.get("/api/studies", headers=ADMIN).json()
    assert {s["slug"]: (s["completed"], s["counting"]) for s in listed}[slug] == (1, 1)


def test_reload_resumes_the_same_episode_and_step(client):
    p = Recorder(client, "P-resume")
    p.call("POST", "/api/session/consent")
    p.call("POST", "/api/session/instructions")
    first = p.call("POST", "/api/session/episode").json()
    for action in ("UP", "LEFT", "DOWN"):
        p.step(action)
    again = Recorder(client, "P-resume", token=p.joined["token"])  # a reload: the page sends the token it holds
    assert again.joined["resumed"] and again.joined["token"] == p.joined["token"]
    s = again.state()
    assert s["phase"] == "practice" and s["episode"]["episode_id"] == first["episode_id"] and s["episode"]["step"] == 3
    assert again.call("POST", "/api/session/episode").json()["step"] == 3
    retry = again.call("POST", "/api/session/steps", json={"seq": 3, "action": "DOWN"})
    assert retry.status_code == 200 and retry.json()["step"] == 3
    assert again.call("POST", "/api/session/steps", json={"seq": 5, "action": "DOWN"}).status_code == 409
    assert again.call("POST", "/api/session/next").status_code == 409  # not over yet
    view = client.get("/api/session/episode/view.png", params={"token": p.joined["token"], "seq": 3})
    assert view.status_code == 200 and view.content[:4] == b"\x89PNG"


def test_phase_rules_and_tokens(client):
    assert client.get("/api/session").status_code == 401
    assert client.get("/api/session", headers={"X-Participant-Token": "forged"}).status_code == 401
    p = Recorder(client, "P-order")
    assert p.call("POST", "/api/session/episode").status_code == 409
    assert p.call("POST", "/api/session/instructions").status_code == 409
    assert p.call("POST", "/api/session/questionnaire", json={"answers": {}}).status_code == 409
    assert p.call("POST", "/api/session/steps", json={"seq": 1, "action": "UP"}).status_code == 409
    events = {"events": [{"type": "focus", "client_ts": 1.0}, {"type": "blur", "client_ts": 2.0, "detail": {"why": "tab"}}]}
    before = p.call("POST", "/api/session/events", json=events)  # nothing is recorded before consent
    assert before.status_code == 409 and "consent" in before.json()["detail"]
    assert p.call("POST", "/api/session/events", json={"events": [{"type": "bad type!"}]}).status_code == 422
    assert p.call("POST", "/api/session/consent").json()["phase"] == "instructions"
    assert p.call("POST", "/api/session/consent").json()["phase"] == "instructions"  # idempotent
    assert p.call("POST", "/api/session/events", json=events).json() == {"stored": 2}
    assert client.post("/api/studies/demo/participants", json={"pid": "has space"}).status_code == 422


def test_trial_order_is_randomised_per_participant_and_stable(client):
    """Each participant plays its own 3 of the demo's pool of 30, assigned at consent, least played first."""
    for i in range(6):
        p = Recorder(client, f"P-rand-{i}")
        p.call("POST", "/api/session/consent")
        p.call("POST", "/api/session/instructions")
    rows = client.get("/api/studies/demo/export", params={"table": "participants"}, headers=ADMIN).json()["participants"]
    orders = [tuple(row["trial_order"]) for row in rows]
    assert all(len(set(order)) == 3 for order in orders)
    assert len({level for order in orders for level in order}) == 18  # 6 x 3 of 30: no level played twice yet
    again = client.get("/api/studies/demo/export", params={"table": "participants"}, headers=ADMIN).json()
    assert [tuple(row["trial_order"]) for row in again["participants"]] == orders  # stable


def _walk(value, path=()):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _walk(v, path + (k,))
    elif isinstance(value, list):
        for v in value:
            yield from _walk(v, path)
    yield path, value


def test_no_leak_of_targets_or_levels_before_an_episode_ends(client):
    """Every participant-facing response during play: no level, no target cells until done."""
    p = Recorder(client, "P-leak")
    complete_demo(client, p)
    p.call("POST", "/api/session/questionnaire", json={"answers": {}})
    export = client.get("/api/studies/demo/export", headers=ADMIN).json()
    mine = [e for e in export["episodes"] if e["participant_id"] == p.joined["participant_id"]]
    secrets_by_episode = {e["episode_id"]: e for e in mine}
    level_strings = {str(e["level"]) for e in mine if e["kind"] == "trial"}  # practice levels are small numbers
    assert len(level_strings) == 3
    for url, r in p.seen:
        text = r.text if "image" not in r.headers.get("content-type", "") else ""
        blob = text + json.dumps(dict(r.headers))
        for level in level_strings:
            assert level not in blob, (url, level)
        if not text.startswith(("{", "[")):
            continue
        body = r.json()
        for path, _value in _walk(body):
            if path and path[-1] in SECRET_KEYS and path[-1] != "target_cells":
                raise AssertionError(f"{url} sent {path[-1]}")
        eid = (body.get("episode") or {}).get("episode_id") if isinstance(body, dict) else None
        eid = eid or (body.get("episode_id") if isinstance(body, dict) else None)
        cells_sent = [v for path, v in _walk(body) if path and path[-1] == "target_cells" and v is not None]
        if cells_sent:
            # allowed only in the answer that ends an episode, or about an episode already over
            assert body.get("done") or (body.get("episode") or {}).get("done"), url
        if eid in secrets_by_episode and not (body.get("done") or (body.get("episode") or {}).get("done")):
            cells = secrets_by_episode[eid]["target_cells"]
            for perm in itertools.permutations(cells):
                assert json.dumps(list(perm)) not in text and json.dumps(list(perm), separators=(",", ":")) not in text
    # the participant's episodes are not reachable through the open episodes API either
    for eid in secrets_by_episode:
        assert client.get(f"/api/episodes/{eid}").status_code == 404
        assert client.get(f"/api/episodes/{eid}/view.png").status_code == 404
        assert client.post(f"/api/episodes/{eid}/steps", json={"seq": 1, "action": "UP"}).status_code == 404


def test_visited_aid_and_custom_study(client):
    protocol = """
slug = "aid"
env = "gaussian"
grid = [5, 5]
n_examples = 1
visited_aid = true
[trials]
levels = [4611686018427387909]
"""
    r = client.post("/api/studies", json={"protocol": protocol}, headers=ADMIN)
    assert r.status_code == 201 and r.json()["slug"] == "aid"
    assert client.post("/api/studies", json={"protocol": protocol}, headers=ADMIN).status_code == 409
    bad = client.post("/api/studies", json={"protocol": protocol.replace("4611686018427387909", "5")}, headers=ADMIN)
    assert bad.status_code == 422 and "training level" in bad.json()["detail"]
    p = Recorder(client, "P-aid", slug="aid")
    p.call("POST", "/api/session/consent")
    assert p.call("POST", "/api/session/instructions").json()["phase"] == "trials"  # no practice
    e = p.call("POST", "/api/session/episode").json()
    assert e["grid"] == [5, 5] and e["visited"] == [e["position"]]
    last = oracle_play(client, p)
    s = p.call("POST", "/api/session/next").json()
    assert s["phase"] == "complete" and len(s["completion_code"]) == 10  # no questionnaire, random code
    assert last["done"]


def test_reproduce_table_reads_human_rows_from_the_study_database(tmp_path):
    """`vsearch reproduce table --db` gets the human row through the `vsearch.human_results` plugin."""
    from vsearch_core.experiments.table import compare, human_rows

    url = f"sqlite:///{tmp_path / 'humans.db'}"
    with TestClient(create_app(Settings(database_url=url, admin_token="test-admin"))) as c:
        p = Recorder(c, "P042", slug=counted_study(c))
        complete_demo(c, p)
        p.call("POST", "/api/session/questionnaire", json={"answers": {"difficulty": "3"}})
        guest = Recorder(c, "guest-abc", slug="counted")  # a guest's data never count
        complete_demo(c, guest)
        guest.call("POST", "/api/session/questionnaire", json={"answers": {}})
    rows = human_rows(url)
    assert [(r["env"], r["agent"], r["study"], r["runs"]) for r in rows] == [("gaussian", "human", "counted", 1)]
    row = compare({**rows[0], "kind": "human"}, "gaussian", "human")
    assert row["kind"] == "human" and row["spl"]["thesis"]["mean"] == 0.23 and row["success"]["ours"]["mean"] == 1.0


def test_a_key_press_steps_the_cached_engine_and_never_rebuilds_it(client, monkeypatch):
    """Each step's answer carries the new view; it comes from the live engine as it stands. (It once
    came from an engine rebuilt from scratch on every press, scene and all: tens of ms a key.)"""
    import server.core.live as live

    rebuilds = []
    real = live.rebuild
    monkeypatch.setattr(live, "rebuild", lambda *a: rebuilds.append(a) or real(*a))
    p = Recorder(client, "no-rebuild")
    p.call("POST", "/api/session/consent")
    p.call("POST", "/api/session/instructions")
    episode = p.call("POST", "/api/session/episode").json()
    p.seq = episode["step"]
    engine = client.app.state.lives.get(episode["episode_id"]).engine
    views = set()
    for action in ("DOWN", "UP", "RIGHT", "LEFT") * 3:
        answer = p.step(action)
        assert answer.status_code == 200, answer.text
        views.add(answer.json()["view"])
    assert rebuilds == [] and client.app.state.lives.get(episode["episode_id"]).engine is engine
    assert int(engine.steps[0]) == p.seq and len(views) > 1


def test_a_key_press_reads_the_database_once_and_the_protocol_from_the_cache(client):
    """The usual press: one SELECT (the participant and their episode together, no study row), its step
    in the worker's group commit, the view from the cached engine, and the study's protocol parsed once."""
    from sqlalchemy import event

    p = Recorder(client, "one-trip")
    p.call("POST", "/api/session/consent")
    p.call("POST", "/api/session/instructions")
    episode = p.call("POST", "/api/session/episode").json()
    p.seq = episode["step"]
    assert p.step("DOWN").status_code == 200  # warm: the participant's activity stamp is fresh now
    protocols = client.app.state.caches.protocols
    loads = protocols.loads
    statements: list[str] = []
    engine = client.app.state.db.engine
    listen = lambda conn, cursor, sql, *rest: statements.append(" ".join(sql.split()))  # noqa: E731
    event.listen(engine, "before_cursor_execute", listen)
    commits = client.app.state.commits
    committed = commits.committed
    try:
        for action in ("UP", "RIGHT", "LEFT", "DOWN"):
            answer = p.step(action)
            assert answer.status_code == 200, answer.text
            assert answer.json()["view"].startswith("data:image/png;base64,")
    finally:
        event.remove(engine, "before_cursor_execute", listen)
    assert len(statements) == 4, statements
    assert all(sql.startswith("SELECT") and "FROM participants LEFT OUTER JOIN episodes" in sql
               and "studies" not in sql for sql in statements), statements
    assert commits.committed == committed + 4  # each step stored by the group commit, before its answer
    assert protocols.loads == loads == 1  # parsed once for this app, by the first request that needed it
