"""Issue 14: the attacks of the security test, replayed against a real `vsearch serve` with bounded loops.

One server with small limits serves most tests; each test speaks as its own client
(uvicorn trusts X-Forwarded-For from the loopback proxy address), so quotas do not
leak between tests. No test reads a clock: the timed parts are benchmarks, each against a
baseline of its run (step p95 under attack and RSS through floods in benchmarks/abuse.py; upload
refusals, health under idle connections and the 408 deadline in benchmarks/hardening_timings.py).
"""

from __future__ import annotations

import io
import re
import socket
import threading
import time

import httpx
import pytest

from server.testing import ServerProcess, bomb_checkpoint, rss_bytes

ADMIN_TOKEN = "hardening-admin-token-of-24-chars-or-more"
ADMIN = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
LEVEL = 1_000_000_000
HEADER_TIMEOUT = 1.5
BODY_TIMEOUT = 2
LIMITS = {
    "VSEARCH_BODY_TIMEOUT": str(BODY_TIMEOUT),
    "VSEARCH_REQUESTS_PER_SECOND": "1000",
    "VSEARCH_EPISODES_PER_MINUTE": "8",
    "VSEARCH_JOINS_PER_CLIENT_PER_MINUTE": "4",
    "VSEARCH_EVENTS_PER_PARTICIPANT": "600",
    "VSEARCH_EVALUATION_QUEUE": "2",
    "VSEARCH_EVALUATIONS_PER_CLIENT": "1",
    "VSEARCH_AGENT_WORKERS": "1",
    "VSEARCH_AGENT_QUEUE": "2",
    "VSEARCH_LIVE_BYTES": str(128 * 1024 * 1024),
    "VSEARCH_CHECKPOINT_TENSOR_LIMIT": str(8 * 1024 * 1024),
}


def client(ip: str) -> dict[str, str]:
    return {"X-Forwarded-For": ip}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hardening")
    env = dict(LIMITS, VSEARCH_DATA_DIR=str(tmp / "data"))
    proc = ServerProcess(f"sqlite:///{tmp / 'hard.db'}", admin_token=ADMIN_TOKEN, log_path=tmp / "server.log",
                         extra_env=env, extra_args=["--header-timeout", str(HEADER_TIMEOUT), "--keep-alive", "2",
                                                    "--limit-concurrency", "48", "--max-pending", "20"])
    proc.tmp = tmp
    with proc:
        yield proc


@pytest.fixture
def http(server):
    with httpx.Client(base_url=server.url, timeout=60) as c:
        yield c


def stats(http) -> dict:
    r = http.get("/api/admin/stats", headers=ADMIN)
    assert r.status_code == 200, r.text
    return r.json()


def tiny_checkpoint(tmp_path, **overrides) -> bytes:
    """A real (untrained) temporal checkpoint for a 3x3 grid, with some metadata replaced."""
    import torch

    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint

    path = save_checkpoint(tmp_path / "tiny.pt", make_agent("temporal", (3, 3)), env="gaussian",
                           train_levels=None, config={}, global_step=0)
    ckpt = torch.load(path, weights_only=True)
    ckpt.update(overrides)
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    return buf.getvalue()


# ---- 8. bad input is a clear 4xx, never a 500 ------------------------------------------------
def test_bad_input_is_a_4xx(server, http, tmp_path):
    assert http.get("/static/%00").status_code == 404
    assert http.get("/static/" + "a" * 300).status_code == 404
    assert http.get("/static/" + "a/" * 200).status_code == 404
    nested = "x = " + "[" * 5000 + "]" * 5000
    r = http.post("/api/studies", json={"protocol": nested}, headers=ADMIN)
    assert r.status_code == 422 and "nested" in r.json()["detail"]
    nested_tables = "".join(f"[{'a.' * 1200}b]\n")
    assert http.post("/api/studies", json={"protocol": nested_tables}, headers=ADMIN).status_code == 422
    for bad in ({"env": {"name": "gaussian"}}, {"grid": 10}, {"grid": ["a", 10]}, {"version": "1"},
                {"arch": {"hidden": 10**9}}, {"kind": "evil"}):
        r = http.post("/api/policies", headers=ADMIN, files={"file": ("bad.pt", tiny_checkpoint(tmp_path, **bad))})
        assert r.status_code == 422, (bad, r.text)
    policies = server.tmp / "data" / "policies"
    assert not policies.exists() or not list(policies.iterdir())  # nothing written, no orphan .pt
    good = http.post("/api/policies", headers=ADMIN, files={"file": ("tiny.pt", tiny_checkpoint(tmp_path))})
    assert good.status_code == 201, good.text
    assert [p.name for p in policies.iterdir()] == [f"{good.json()['id']}.pt"]


# ---- 7. zip-bomb checkpoints, and the token check before the body --------------------------
def test_zip_bomb_checkpoints_are_refused_before_loading(server, http):
    """Refused unread: the server's memory stays far below what the tensors would take (how long a
    refusal takes, against a good upload, is in benchmarks/hardening_timings.py)."""
    bomb = bomb_checkpoint(64 * 1024 * 1024)  # about 65 KB expanding to 64 MB
    r = http.post("/api/policies", headers=ADMIN, files={"file": ("bomb.pt", bomb)})
    assert r.status_code == 422 and "compressed" in r.json()["detail"], r.text
    big = bomb_checkpoint(10 * 1024 * 1024, compressed=False)  # stored, but over the tensor limit
    r = http.post("/api/policies", headers=ADMIN, files={"file": ("big.pt", big)})
    assert r.status_code == 422 and "limit" in r.json()["detail"], r.text
    assert rss_bytes(server.pid) < 2 * 1024**3


def test_upload_token_is_checked_before_the_body_is_read(server):
    """A 16 MB upload without the token is answered 401 at once, without sending (or reading) the body."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=5) as s:
        s.sendall(b"POST /api/policies HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; boundary=b\r\n"
                  b"Content-Length: 16000000\r\n\r\n")
        head = s.recv(4096)
    assert head.startswith(b"HTTP/1.1 401"), head


# ---- 6. a panel id alone is not a credential --------------------------------------------------
def test_pid_takeover_gets_the_answer_of_an_unknown_pid(server, http):
    ip = client("10.0.6.1")
    victim = http.post("/api/studies/demo/participants", json={"pid": "VICTIM-1"}, headers=ip)
    assert victim.status_code == 201
    v = victim.json()
    vh = {"X-Participant-Token": v["token"]}
    assert http.post("/api/session/consent", headers=vh).json()["phase"] == "instructions"

    attacker = http.post("/api/studies/demo/participants", json={"pid": "VICTIM-1"}, headers=client("10.0.6.2"))
    a = attacker.json()
    assert attacker.status_code == victim.status_code == 201  # the same answer as a fresh pid
    assert set(a) == set(v) and a["resumed"] is False and len(a["token"]) == len(v["token"])
    assert a["token"] != v["token"] and a["participant_id"] != v["participant_id"]
    # the attacker got a session of their own, not the victim's
    assert http.get("/api/session", headers={"X-Participant-Token": a["token"]}).json()["phase"] == "consent"
    assert http.get("/api/session", headers=vh).json()["phase"] == "instructions"
    listed = {p["participant_id"]: p for p in http.get("/api/admin/participants", params={"study": "demo"},
                                                       headers=ADMIN).json()}
    assert listed[a["participant_id"]]["claimed_pid"] == "VICTIM-1"
    assert listed[v["participant_id"]]["pid"] == "VICTIM-1" and listed[v["participant_id"]]["claimed_pid"] is None
    assert "VICTIM-1" in server.log_path.read_text() and "without its token" in server.log_path.read_text()

    # with proof, the same pid resumes: the token in the body or header, or the panel session id
    again = http.post("/api/studies/demo/participants", json={"pid": "VICTIM-1", "token": v["token"]}, headers=ip)
    assert again.status_code == 200 and again.json() == {**v, "resumed": True}
    again = http.post("/api/studies/demo/participants", json={"pid": "VICTIM-1"}, headers={**ip, **vh})
    assert again.status_code == 200 and again.json()["token"] == v["token"]
    panel = http.post("/api/studies/demo/participants", json={"pid": "PANEL-1", "panel_session": "SESS-A"},
                      headers=ip).json()
    back = http.post("/api/studies/demo/participants", json={"pid": "PANEL-1", "panel_session": "SESS-A"},
                     headers=client("10.0.6.3"))
    assert back.status_code == 200 and back.json()["token"] == panel["token"]
    other = http.post("/api/studies/demo/participants", json={"pid": "PANEL-1", "panel_session": "SESS-B"},
                      headers=client("10.0.6.3"))
    assert other.status_code == 201 and other.json()["token"] != panel["token"]


def test_joins_are_rate_limited(http):
    study = """slug = "rate"\ntitle = "Rate"\nenv = "gaussian"\nn_examples = 0\nconsent_html = "<p>c</p>"
instructions_html = "<p>i</p>"\n[trials]\ncount = 1\n"""
    assert http.post("/api/studies", json={"protocol": study}, headers=ADMIN).status_code == 201
    codes = [http.post("/api/studies/rate/participants", json={"pid": f"R-{i}"}, headers=client("10.0.7.1")).status_code
             for i in range(6)]
    assert codes == [201] * 4 + [429] * 2  # 4 joins per client per minute
    limited = http.post("/api/studies/rate/participants", json={"pid": "R-x"}, headers=client("10.0.7.1"))
    assert int(limited.headers["Retry-After"]) >= 1
    more = [http.post("/api/studies/rate/participants", json={"pid": f"S-{i}"}, headers=client(f"10.0.7.{10 + i}"))
            for i in range(4)]
    # no cap per study: joins hold no place until consent, so joins from many addresses lock no one out
    assert [r.status_code for r in more] == [201] * 4


# ---- 10. write quotas ---------------------------------------------------------------------------
def test_events_per_participant_are_capped(http):
    joined = http.post("/api/studies/demo/participants", json={"pid": "EVENTS-1"}, headers=client("10.0.10.1")).json()
    h = {"X-Participant-Token": joined["token"]}
    assert http.post("/api/session/consent", headers=h).status_code == 200  # nothing is recorded before consent
    batch = {"events": [{"type": "keydown", "client_ts": float(i)} for i in range(500)]}
    codes = [http.post("/api/session/events", json=batch, headers=h).status_code for _ in range(4)]
    assert codes == [200, 429, 429, 429]  # 600 at most: the second batch of 500 would pass the cap
    small = http.post("/api/session/events", json={"events": batch["events"][:100]}, headers=h)
    assert small.status_code == 200 and small.json()["stored"] == 100
    rows = http.get("/api/studies/demo/export", params={"table": "events"}, headers=ADMIN).json()["events"]
    assert sum(1 for e in rows if e["participant_id"] == joined["participant_id"]) == 600


# ---- 2. every resource bounded: grid cap, episode quota, engines by bytes, no 404 in the cache --
def test_grid_cap_and_episode_quota(http):
    ip = client("10.0.2.1")
    big = http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL, "grid": 32}, headers=ip)
    assert big.status_code == 422 and "admin" in big.json()["detail"]
    codes = [http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL + i}, headers=ip).status_code
             for i in range(12)]
    assert codes[:8] == [201] * 8 and codes[-1] == 429 and set(codes) == {201, 429}, codes  # 8 per minute
    r = http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL}, headers=ip)
    assert r.status_code == 429 and int(r.headers["Retry-After"]) >= 1
    other = http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL}, headers=client("10.0.2.2"))
    assert other.status_code == 201  # another client's quota is its own


def test_live_engines_are_bounded_by_bytes(server, http):
    ids = []
    for i in range(5):  # the grid-32 flood, as admin (anonymous clients cannot ask for grid 32 at all)
        r = http.post("/api/episodes", json={"env": "terrain", "level": LEVEL + i, "grid": 32}, headers=ADMIN)
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    s = stats(http)
    assert 0 < s["live"]["bytes"] <= s["live"]["max_bytes"] == 128 * 1024 * 1024  # older engines were evicted
    assert s["rss_bytes"] < 2 * 1024**3
    r = http.post(f"/api/episodes/{ids[0]}/steps", json={"seq": 1, "action": "UP"})
    assert r.status_code == 200 and r.json()["step"] == 1  # an evicted engine is rebuilt from its steps


def test_made_up_episode_ids_never_enter_the_cache(http):
    e = http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL}, headers=ADMIN).json()
    assert http.post(f"/api/episodes/{e['id']}/steps", json={"seq": 1, "action": "UP"}).status_code == 200
    before = stats(http)["live"]["engines"]
    for i in range(300):
        r = http.post(f"/api/episodes/made-up-{i}/steps", json={"seq": 1, "action": "UP"})
        assert r.status_code == 404
    for i in range(50):
        assert http.get(f"/api/episodes/made-up-{i}/view.png").status_code == 404
    assert stats(http)["live"]["engines"] == before
    assert http.post(f"/api/episodes/{e['id']}/steps", json={"seq": 2, "action": "UP"}).status_code == 200


# ---- 1. agent episodes off the request path, with a cap --------------------------------------
def test_agent_episodes_are_capped_and_steps_keep_going(http, server):
    e = http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL}, headers=ADMIN).json()
    results: list[httpx.Response] = []

    def agent(i: int) -> None:
        with httpx.Client(base_url=server.url, timeout=120) as c:
            results.append(c.post("/api/episodes", json={"env": "gaussian", "level": LEVEL + i, "agent": "spatial"},
                                  headers=client(f"10.0.1.{i}")))

    threads = [threading.Thread(target=agent, args=(i,)) for i in range(6)]
    for t in threads:
        t.start()
    seq = 0
    while any(t.is_alive() for t in threads) and seq < 400:  # a player steps on while the agents play
        seq += 1
        r = http.post(f"/api/episodes/{e['id']}/steps", json={"seq": seq, "action": "UP" if seq % 2 else "DOWN"})
        assert r.status_code == 200, r.text
    for t in threads:
        t.join(120)
    codes = sorted(r.status_code for r in results)
    # 201: played within the request's wait; 202: playing on, a play to poll; 503: over the cap
    assert 503 in codes and (201 in codes or 202 in codes) and set(codes) <= {201, 202, 503}, codes
    assert all(int(r.headers["Retry-After"]) >= 1 for r in results if r.status_code == 503)
    assert all(r.json()["done"] and r.json()["replay_id"] for r in results if r.status_code == 201)
    for r in results:
        if r.status_code == 202:
            assert r.headers["Location"] == r.json()["url"]
            for _ in range(600):
                play = http.get(r.json()["url"]).json()
                if play["status"] != "playing":
                    break
                time.sleep(0.1)
            assert play["status"] == "done" and play["episode"]["done"] and play["episode"]["replay_id"], play
    # the player's step latency under an agent flood, against no flood: benchmarks/abuse.py (agent-flood)
    assert http.get(f"/api/episodes/{e['id']}").json()["step"] == seq


# ---- 5. evaluations: admin or a per-client quota, and a bounded queue ---------------------------
def test_evaluations_have_a_quota_and_a_bounded_queue(http):
    job = {"env": "gaussian", "agent": "exhaustive", "episodes": 100, "runs": 3}
    first = http.post("/api/evaluations", json=job, headers=client("10.0.5.1"))
    assert first.status_code == 202
    second = http.post("/api/evaluations", json=job, headers=client("10.0.5.1"))
    assert second.status_code == 429 and int(second.headers["Retry-After"]) >= 1
    too_big = http.post("/api/evaluations", json={**job, "runs": 5}, headers=client("10.0.5.9"))
    assert too_big.status_code == 422 and "at most 300 episodes" in too_big.json()["detail"]
    admin = [http.post("/api/evaluations", json={**job, "runs": 5}, headers=ADMIN).status_code for _ in range(3)]
    assert admin == [202] * 3  # the admin has no quota, and its jobs (a lane of their own) take no queue place
    for i in range(2, 6):  # other addresses: the queue takes 2 anonymous jobs (the first may be running already)
        full = http.post("/api/evaluations", json=job, headers=client(f"10.0.5.{i}"))
        if full.status_code != 202:
            break
    assert i <= 4 and full.status_code == 503 and int(full.headers["Retry-After"]) >= 1 and "queue" in full.json()["detail"]


# ---- 3. idle and slowloris connections are closed; health keeps answering -----------------------
def test_idle_and_slow_connections_are_closed(server):
    """60 idle or slowloris connections (more than --limit-concurrency 48): a player still gets in.

    Connections that never sent a request are capped (--max-pending 20, oldest closed first)
    and each must send its request head within --header-timeout, so the attacker cannot hold
    the concurrency slots that the players' connections need.
    """
    player = httpx.Client(base_url=server.url, timeout=5)
    assert player.get("/api/health").status_code == 200  # a client that already talks to the server
    socks = []
    for i in range(60):
        s = socket.create_connection(("127.0.0.1", server.port), timeout=5)
        if i % 2:
            s.sendall(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")  # a request head that never ends
        socks.append(s)
    assert player.get("/api/health").status_code == 200  # how fast, against no attack: benchmarks/hardening_timings.py
    assert httpx.get(server.url + "/api/health", timeout=5).status_code == 200  # and a new client too
    for _ in range(int(HEADER_TIMEOUT * 4)):  # a slowloris trickle does not keep a connection alive
        for s in socks[1::2]:
            try:
                s.sendall(b"X")
            except OSError:
                pass
        time.sleep(0.5)
    deadline = time.monotonic() + HEADER_TIMEOUT + 5
    closed = 0
    for s in socks:
        s.settimeout(max(0.1, deadline - time.monotonic()))
        try:
            while s.recv(4096):
                pass
            closed += 1
        except (ConnectionResetError, BrokenPipeError):
            closed += 1
        except TimeoutError:
            pass
        s.close()
    assert closed == len(socks)
    assert httpx.get(server.url + "/api/health", timeout=5).status_code == 200
    player.close()
    log = server.log_path.read_text()
    assert "Traceback" not in log
    assert len(re.findall(r"closed an idle connection", log)) <= 3  # one line per burst, with a count


# ---- 9. secrets: the admin token is in neither the database nor the log ------------------------
def test_admin_token_is_not_stored_or_logged_and_query_tokens_are_redacted(tmp_path):
    db = tmp_path / "secret.db"
    log = tmp_path / "server.log"
    first = ServerProcess(f"sqlite:///{db}", admin_token=None, log_path=log, access_log=True, log_level="info")
    with first, httpx.Client(base_url=first.url, timeout=30) as http:
        text = log.read_text()
        token = re.search(r"generated admin token (\S+)", text).group(1)
        assert http.get("/api/studies", headers={"Authorization": f"Bearer {token}"}).status_code == 200
        joined = http.post("/api/studies/demo/participants", json={"pid": "LOG-1"}).json()
        http.get("/api/session/episode/view.png", params={"token": joined["token"], "seq": 1})
    text = log.read_text()
    assert text.count(token) == 1  # printed once, when generated
    assert joined["token"] not in text and "token=[redacted]" in text
    for path in (db, tmp_path / "secret.db-wal"):
        if path.exists():
            assert token.encode() not in path.read_bytes()
            assert path.stat().st_mode & 0o077 == 0
    data = tmp_path / "secret.db.data"
    assert data.stat().st_mode & 0o077 == 0
    assert (data / "admin-token").read_text().strip() == token and (data / "admin-token").stat().st_mode & 0o077 == 0
    second = ServerProcess(f"sqlite:///{db}", admin_token=None, log_path=log, port=first.port)
    with second:
        assert httpx.get(second.url + "/api/studies", headers={"Authorization": f"Bearer {token}"}).status_code == 200
        assert httpx.get(second.url + "/api/studies", headers={"Authorization": "Bearer nope"}).status_code == 401
    assert log.read_text().count(token) == 1  # not printed again on the restart


def test_policy_cache_loads_a_checkpoint_once():
    from server.services.players import POLICIES, load_agent
    from vsearch_core.envs.specs import make_spec

    spec = make_spec("gaussian")
    before = POLICIES.loads
    a = load_agent("spatial", spec, seed=1)
    b = load_agent("spatial", spec, seed=2)
    assert a is b and POLICIES.loads == before + 1


def test_a_slow_body_gets_408_and_frees_its_slot(server):
    """A request head followed by a body that never completes is answered 408 after --body-timeout."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as s:
        s.sendall(b"POST /api/episodes HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                  b"Content-Length: 100\r\n\r\n{\"env\"")
        head = s.recv(4096)
    assert head.startswith(b"HTTP/1.1 408"), head  # after how long: benchmarks/hardening_timings.py
    assert httpx.get(server.url + "/api/health").status_code == 200


def test_one_client_is_held_to_a_request_rate(tmp_path):
    """Beyond `requests_per_second` (bursts of twice that) a client gets 429 before any work; admin is exempt."""
    from fastapi.testclient import TestClient

    from server.api.main import create_app
    from server.core.settings import Settings

    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'rate.db'}", admin_token=ADMIN_TOKEN,
                              requests_per_second=5, refusal_delay_s=0, create_demo=False))
    with TestClient(app) as c:
        codes = [c.post("/api/episodes/nope/steps", json={"seq": 1, "action": "UP"}).status_code for _ in range(30)]
        assert codes[:10] == [404] * 10 and codes[-1] == 429, codes
        limited = c.get("/api/health")
        assert limited.status_code == 429 and int(limited.headers["Retry-After"]) >= 1
        assert c.get("/api/health", headers=ADMIN).status_code == 200


def test_worker_processes_get_their_settings_and_limits_through_the_pickled_config(tmp_path):
    """`vsearch serve --workers N` hands each spawned worker its settings and protocol limits inside
    uvicorn's Config (which uvicorn pickles into the worker), not through os.environ."""
    import functools
    import pickle

    from server.api.main import create_app
    from server.core.protocol import HeaderDeadlineH11Protocol, ServeConfig
    from server.core.settings import Settings

    settings = Settings(database_url=f"sqlite:///{tmp_path / 'w.db'}", max_requests=33, jobs_recovered=True)
    config = ServeConfig(functools.partial(create_app, settings), factory=True, workers=2,
                         http=HeaderDeadlineH11Protocol, header_timeout=3.5, max_pending=7)
    worker = pickle.loads(pickle.dumps(config))
    assert (worker.header_timeout, worker.max_pending) == (3.5, 7)
    assert worker.app.args[0].max_requests == 33 and worker.app.args[0].database_url == settings.database_url
    protocol = HeaderDeadlineH11Protocol(worker, server_state=type("S", (), {"connections": set(), "tasks": set(),
                                                                               "default_headers": [], "total_requests": 0})(),
                                         app_state={})
    assert (protocol.header_timeout, protocol.max_pending) == (3.5, 7)
