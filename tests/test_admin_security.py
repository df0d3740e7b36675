"""The admin attacks of the ASVS level 1 review, replayed against a real `vsearch serve`.

A cookie-authenticated state change from another origin or without its CSRF token changes
nothing (403); a login cookie ends at logout, when idle and after its lifetime, and nothing in
the database makes one; wrong admin tokens are throttled (429 + Retry-After); a short
VSEARCH_ADMIN_TOKEN is refused at start; pages carry the security headers; a spreadsheet
formula in an answer is exported defused, and pids cannot start like one. The Chromium side
(an attacker page on another port, /docs under the policy) is tests/browser/test_admin_csrf_headers.py.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sqlite3
import subprocess
import sys
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from server.testing import REPO, ServerProcess, clients_on_each_worker

TOKEN = "admin-security-token-0123456789abcdef"
BEARER = {"Authorization": f"Bearer {TOKEN}"}
IDLE_S, MAX_S = 3, 10
PER_CLIENT, SERVER_WIDE = 10, 60  # the settings' defaults
SHEET = """slug = "sheet"
title = "Spreadsheet"
env = "gaussian"
grid = [5, 5]
n_examples = 0
preview = false

[trials]
count = 1

[[questionnaire]]
id = "strategy"
text = "How did you search?"
kind = "text"
"""
FORMULA = '=HYPERLINK("http://evil/","click")'


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("admin-security")
    env = {"VSEARCH_DATA_DIR": str(tmp / "data"), "VSEARCH_REQUESTS_PER_SECOND": "1000",
           "VSEARCH_ADMIN_SESSION_IDLE_S": str(IDLE_S), "VSEARCH_ADMIN_SESSION_MAX_S": str(MAX_S),
           "VSEARCH_AGENT_WORKERS": "1", "OMP_NUM_THREADS": "1"}
    with ServerProcess(f"sqlite:///{tmp / 'admin.db'}", admin_token=TOKEN, log_path=tmp / "server.log",
                       extra_env=env) as proc:
        proc.db_path = tmp / "admin.db"
        yield proc


def client(server, ip: str) -> httpx.Client:
    """A client at its own address (uvicorn trusts X-Forwarded-For from the loopback), so quotas stay apart."""
    return httpx.Client(base_url=server.url, headers={"X-Forwarded-For": ip}, timeout=60, follow_redirects=False)


def login(server, ip: str) -> tuple[httpx.Client, str]:
    """A browser-like client logged in through the form, and its session's CSRF token from a page."""
    c = client(server, ip)
    r = c.post("/admin/login", data={"token": TOKEN}, headers={"Origin": server.url})
    assert r.status_code == 303, r.text
    page = c.get("/admin/studies/demo")
    assert page.status_code == 200
    return c, re.search(r'name="csrf_token" value="([0-9a-f]{64})"', page.text).group(1)


def study(server, slug: str = "demo") -> dict:
    return next(s for s in httpx.get(server.url + "/api/studies", headers=BEARER).json() if s["slug"] == slug)


# ---- CSRF ------------------------------------------------------------------------------------------------
def test_cookie_state_changes_from_another_origin_or_without_the_token_change_nothing(server):
    admin, csrf = login(server, "10.1.0.1")
    _, other_csrf = login(server, "10.1.0.2")
    same = {"Origin": server.url}
    attacks = [
        ({"Origin": "http://127.0.0.1:18150"}, {"csrf_token": csrf}),  # another port: same site, other origin
        ({"Origin": "http://evil.example"}, {"csrf_token": csrf}),
        ({"Origin": "null"}, {"csrf_token": csrf}),
        ({}, {"csrf_token": csrf}),  # curl: no Origin, no Sec-Fetch-Site
        ({"Sec-Fetch-Site": "same-site", "Origin": server.url}, {"csrf_token": csrf}),
        (same, {}),  # from our origin but without the token
        (same, {"csrf_token": other_csrf}),  # another session's token
        (same, {"csrf_token": "0" * 64}),
    ]
    for headers, token in attacks:
        for path, form in (("/admin/studies/demo/state", {"state": "closed"}),
                           ("/admin/studies/demo/publish", {"published": "true"})):
            r = admin.post(path, data=form | token, headers=headers)
            assert r.status_code == 403, (path, headers, token, r.status_code)
            assert "nothing was done" in r.text
    # the JSON admin API with the cookie: the same rule, the token in X-CSRF-Token
    for headers in ({"Origin": "http://127.0.0.1:18150", "X-CSRF-Token": csrf}, {"Origin": server.url},
                    {"X-CSRF-Token": csrf}):
        r = admin.post("/api/admin/studies/demo/state", json={"state": "closed"}, headers=headers)
        assert r.status_code == 403, (headers, r.text)
    s = study(server)
    assert s["state"] == "open" and s["published"] is False

    # from the admin page itself: done
    r = admin.post("/admin/studies/demo/state", data={"state": "closed", "csrf_token": csrf}, headers=same)
    assert r.status_code == 303 and "notice=" in r.headers["location"]
    assert study(server)["state"] == "closed"
    r = admin.post("/api/admin/studies/demo/state", json={"state": "open"},
                   headers={"Sec-Fetch-Site": "same-origin", "X-CSRF-Token": csrf})
    assert r.status_code == 200 and study(server)["state"] == "open"
    # scripts with the bearer token need neither
    assert httpx.post(server.url + "/api/admin/studies/demo/state", json={"state": "open"}, headers=BEARER,
                      ).status_code == 200

    # a login posted from another page is refused too (no cookie is set)
    stranger = client(server, "10.1.0.3")
    r = stranger.post("/admin/login", data={"token": TOKEN}, headers={"Origin": "http://127.0.0.1:18150"})
    assert r.status_code == 403 and "set-cookie" not in r.headers
    log = server.log_path.read_text()
    assert "refused a cookie-authenticated POST /admin/studies/demo/publish" in log
    assert "Traceback" not in log


# ---- sessions --------------------------------------------------------------------------------------------
EXPORT = "/api/studies/demo/export?format=csv&table=participants"


def test_login_cookies_end_at_logout_when_idle_and_after_their_lifetime(server):
    admin, csrf = login(server, "10.2.0.1")
    cookie = admin.cookies["vsearch_admin"]
    assert admin.get(EXPORT).status_code == 200
    r = admin.post("/admin/logout", data={"csrf_token": csrf}, headers={"Origin": server.url})
    assert r.status_code == 303
    with httpx.Client(base_url=server.url, cookies={"vsearch_admin": cookie}) as after:
        assert after.get(EXPORT).status_code == 401  # revoked on the server, not just forgotten by the browser

    idle, _ = login(server, "10.2.0.2")
    assert idle.get(EXPORT).status_code == 200
    time.sleep(IDLE_S + 1)
    assert idle.get(EXPORT).status_code == 401

    busy, _ = login(server, "10.2.0.3")
    started = time.monotonic()
    codes = []
    while time.monotonic() - started < MAX_S + 2:
        codes.append((time.monotonic() - started, busy.get(EXPORT).status_code))
        time.sleep(0.7)
    assert all(code == 200 for t, code in codes if t < MAX_S - 1), codes  # kept alive by use...
    assert codes[-1][1] == 401, codes  # ...until its lifetime is up


def test_nothing_in_the_database_makes_a_valid_cookie(server):
    admin, _ = login(server, "10.3.0.1")
    assert admin.get(EXPORT).status_code == 200
    conn = sqlite3.connect(server.db_path)
    try:
        stored = dict(conn.execute("SELECT key, value FROM server_config").fetchall())
        sessions = [k for (k,) in conn.execute("SELECT key FROM admin_sessions")]
    finally:
        conn.close()
    assert sessions and admin.cookies["vsearch_admin"] not in sessions  # only the id's hash is kept
    candidates = sessions + [hashlib.sha256(f"vsearch-admin-cookie:{v}".encode()).hexdigest() for v in stored.values()]
    candidates += [hashlib.sha256(f"vsearch-admin-cookie:{hashlib.sha256(TOKEN.encode()).hexdigest()}".encode()
                                  ).hexdigest()]  # the old scheme's cookie, from the token's SHA-256
    for value in candidates:
        assert httpx.get(server.url + EXPORT, cookies={"vsearch_admin": value}).status_code == 401


def test_a_database_token_is_kept_salted_and_slow_and_an_old_unsalted_hash_is_upgraded(tmp_path):
    """A database an older server wrote holds the token's bare SHA-256: it keeps working, and after the
    upgrade nothing unsalted is left."""
    from server.core import migrate
    from server.core.db import Database

    path = tmp_path / "old.db"
    db = Database(f"sqlite:///{path}")
    migrate.upgrade(db.engine, db.url, revision="0004_agent_plays")
    db.dispose()
    old_token = "an-older-generated-admin-token-abcdef"
    legacy = hashlib.sha256(old_token.encode()).hexdigest()
    conn = sqlite3.connect(path)
    conn.execute("INSERT INTO server_config VALUES ('admin_token_sha256', ?)", (legacy,))
    conn.commit()
    conn.close()
    with ServerProcess(f"sqlite:///{path}", admin_token=None, log_path=tmp_path / "server.log",
                       extra_env={"VSEARCH_DATA_DIR": str(tmp_path / "data"), "VSEARCH_CREATE_DEMO": "false"}) as s:
        assert httpx.get(s.url + "/api/studies", headers={"Authorization": f"Bearer {old_token}"}).status_code == 200
        r = httpx.post(s.url + "/admin/login", data={"token": old_token}, headers={"Origin": s.url})
        assert r.status_code == 303 and "vsearch_admin=" in r.headers["set-cookie"]
        old_cookie = hashlib.sha256(f"vsearch-admin-cookie:{legacy}".encode()).hexdigest()
        assert httpx.get(s.url + "/api/admin/participants", cookies={"vsearch_admin": old_cookie}).status_code == 401
    conn = sqlite3.connect(path)
    rows = dict(conn.execute("SELECT key, value FROM server_config").fetchall())
    conn.close()
    assert "admin_token_sha256" not in rows and rows["admin_token_scrypt"].startswith("scrypt$16384$8$1$")
    for p in tmp_path.glob("old.db*"):
        if p.is_file():
            assert legacy.encode() not in p.read_bytes() and old_token.encode() not in p.read_bytes()

    # a new token ends every login
    def logins() -> int:
        conn = sqlite3.connect(path)
        try:
            return conn.execute("SELECT count(*) FROM admin_sessions").fetchone()[0]
        finally:
            conn.close()

    assert logins() == 1
    reset = subprocess.run([sys.executable, "-m", "server", "admin-token", "--reset", "--db", f"sqlite:///{path}"],
                           cwd=REPO, env={k: v for k, v in os.environ.items() if k != "VSEARCH_ADMIN_TOKEN"}
                           | {"PYTHONPATH": str(REPO), "VSEARCH_DATA_DIR": str(tmp_path / "data")},
                           capture_output=True, text=True, timeout=120)
    assert reset.returncode == 0, reset.stderr
    assert logins() == 0


# ---- throttling ------------------------------------------------------------------------------------------
def test_three_hundred_wrong_tokens_from_one_address_are_throttled(server):
    attacker = client(server, "10.4.0.1")
    codes, waits = [], []
    for i in range(300):
        r = attacker.post("/admin/login", data={"token": f"wrong-{i}"}, headers={"Origin": server.url})
        codes.append(r.status_code)
        if r.status_code == 429:
            waits.append(int(r.headers["Retry-After"]))
    refused = codes.count(429)
    print(f"300 wrong tokens from one address: {codes.count(401)} x 401, {refused} x 429")
    assert set(codes) == {401, 429} and codes[:PER_CLIENT] == [401] * PER_CLIENT
    assert refused >= 300 - PER_CLIENT - 3 and min(waits) >= 1  # a few more refill while it runs
    # the bearer API counts the same way; the right token is never held back, even from there
    bearer = [attacker.get("/api/admin/stats", headers={"Authorization": "Bearer nope"}).status_code
              for _ in range(5)]
    assert bearer == [429] * 5
    assert attacker.get("/api/admin/stats", headers=BEARER).status_code == 200
    r = attacker.post("/admin/login", data={"token": TOKEN}, headers={"Origin": server.url})
    assert r.status_code == 303
    log = server.log_path.read_text()
    assert log.count("refused an admin token attempt from 10.4.0.1") >= refused  # each refusal logged


def test_wrong_tokens_from_many_addresses_meet_the_server_wide_limit(server):
    codes = []
    started = time.monotonic()
    for n in range(12):
        with client(server, f"10.5.0.{n}") as c:
            codes += [c.get("/api/admin/stats", headers={"Authorization": f"Bearer wrong-{n}-{i}"}).status_code
                      for i in range(PER_CLIENT)]
    tried = codes.count(401)
    print(f"{len(codes)} wrong bearer tokens from 12 addresses: {tried} x 401, {codes.count(429)} x 429")
    bound = SERVER_WIDE + (time.monotonic() - started) * SERVER_WIDE / 60 + 1  # it refills as it goes
    assert tried <= bound and codes.count(429) >= len(codes) - bound
    assert "too many attempts on this server" in server.log_path.read_text()
    assert httpx.get(server.url + "/api/admin/stats", headers=BEARER).status_code == 200


def test_the_throttle_holds_as_configured_on_two_workers(tmp_path):
    """Counted in the database, not in each worker: 300 wrong tokens from one address over connections to
    both workers get the per-address budget (not twice it), and many addresses the server-wide one."""
    per_client, server_wide = 30, 60
    env = {"VSEARCH_ADMIN_LOGINS_PER_CLIENT_PER_MINUTE": str(per_client),
           "VSEARCH_ADMIN_LOGINS_PER_MINUTE": str(server_wide), "VSEARCH_REQUESTS_PER_SECOND": "1000",
           "VSEARCH_AGENT_WORKERS": "0", "VSEARCH_AGENT_PREWARM": "false"}
    with ServerProcess(f"sqlite:///{tmp_path / 'admin2.db'}", admin_token=TOKEN, log_path=tmp_path / "server.log",
                       workers=2, extra_env=env) as server:
        clients = clients_on_each_worker(server, per_worker=4)

        def attempts(addresses: list[str]) -> Counter:
            def one(i: int) -> int:  # request i on connection i mod 8, so both workers take a share
                http = clients[i % len(clients)]
                r = http.post("/admin/login", data={"token": f"wrong-{i}"},
                              headers={"Origin": server.url, "X-Forwarded-For": addresses[i]})
                assert r.status_code != 429 or int(r.headers["Retry-After"]) >= 1, r.headers
                return r.status_code

            with ThreadPoolExecutor(len(clients)) as pool:
                return Counter(pool.map(one, range(len(addresses))))

        started = time.monotonic()
        one_address = attempts(["10.6.0.1"] * 300)
        bound = 1.1 * (per_client + (time.monotonic() - started) * per_client / 60)  # it refills as it goes
        print(f"300 wrong tokens from one address on 2 workers: {dict(one_address)}; configured {bound / 1.1:.1f}")
        assert set(one_address) == {401, 429} and per_client <= one_address[401] <= bound, one_address
        many = attempts([f"10.7.0.{i // 10}" for i in range(200)])  # 20 addresses, 10 each: under their own
        tried = one_address[401] + many[401]
        bound = 1.1 * (server_wide + (time.monotonic() - started) * server_wide / 60)
        print(f"then 200 from 20 addresses: {dict(many)}; {tried} tried in all, configured {bound / 1.1:.1f}")
        assert set(many) == {401, 429} and server_wide <= tried <= bound, many
        assert "too many attempts on this server" in server.log_path.read_text()
        assert all(http.get("/api/admin/stats", headers=BEARER).status_code == 200 for http in clients)
        for http in clients:
            http.close()


def test_a_short_admin_token_is_refused_at_start_in_one_line(tmp_path):
    env = dict(os.environ, VSEARCH_ADMIN_TOKEN="hunter2-is-too-short", PYTHONPATH=str(REPO))
    r = subprocess.run([sys.executable, "-m", "server", "serve", "--port", "0", "--db", f"sqlite:///{tmp_path / 'x.db'}"],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "VSEARCH_ADMIN_TOKEN is 20 characters; it must be at least 24" in lines[0], r.stderr
    assert not (tmp_path / "x.db").exists()


# ---- headers ---------------------------------------------------------------------------------------------
def test_pages_carry_the_policy_and_exports_and_answers_are_not_cached(server):
    for path in ("/", "/play/demo?pid=P1", "/results", "/replays/nope", "/admin", "/docs", "/redoc", "/static/play.js",
                 "/api/health", "/api/studies/demo/export"):
        r = httpx.get(server.url + path)
        csp = r.headers["content-security-policy"]
        directives = dict(d.strip().split(" ", 1) for d in csp.split(";"))
        assert directives["frame-ancestors"] == "'none'" and directives["default-src"] == "'self'", path
        assert "unsafe" not in directives["script-src"] and "*" not in csp and "http" not in csp, path
        assert r.headers["x-content-type-options"] == "nosniff" and r.headers["referrer-policy"] == "no-referrer", path
        assert r.headers["x-frame-options"] == "DENY", path
    for fmt in ("json", "csv", "codebook"):
        assert httpx.get(server.url + f"/api/studies/demo/export?format={fmt}", headers=BEARER
                         ).headers["cache-control"] == "no-store"
    joined = httpx.post(server.url + "/api/studies/demo/participants", json={"pid": "HEADERS-1"},
                        headers={"X-Forwarded-For": "10.6.0.1"})
    assert joined.headers["cache-control"] == "no-store"
    answers = httpx.get(server.url + "/api/session", headers={"X-Participant-Token": joined.json()["token"]})
    assert answers.status_code == 200 and answers.headers["cache-control"] == "no-store"
    assert httpx.get(server.url + "/static/style.css").headers["cache-control"] == "no-cache"  # its own


# ---- exports ---------------------------------------------------------------------------------------------
def finish_with_answer(server, pid: str, answer: str) -> str:
    """Join "sheet", walk to its one trial's targets (the admin oracle says where), and answer."""
    c = client(server, "10.7.0.1")
    joined = c.post("/api/studies/sheet/participants", json={"pid": pid})
    assert joined.status_code == 201, joined.text
    who = joined.json()["participant_id"]
    h = {"X-Participant-Token": joined.json()["token"]}
    c.post("/api/session/consent", headers=h)
    c.post("/api/session/instructions", headers=h)
    episode = c.post("/api/session/episode", headers=h).json()
    seq, pos, last = episode["step"], episode["position"], None
    targets = httpx.get(server.url + f"/api/admin/participants/{who}/episode", headers=BEARER).json()["target_cells"]
    for r, col in targets:
        if last is not None and last["done"]:
            break
        while pos != [r, col]:
            seq += 1
            move = "DOWN" if pos[0] < r else "UP" if pos[0] > r else "RIGHT" if pos[1] < col else "LEFT"
            last = c.post("/api/session/steps", headers=h, json={"seq": seq, "action": move}).json()
            pos = last["position"]
        if last is None or not last["done"]:
            seq += 1
            last = c.post("/api/session/steps", headers=h, json={"seq": seq, "action": "INDICATE"}).json()
    assert c.post("/api/session/next", headers=h).json()["phase"] == "questionnaire"
    done = c.post("/api/session/questionnaire", headers=h, json={"answers": {"strategy": answer}})
    assert done.status_code == 200 and done.json()["phase"] == "complete" and done.headers["cache-control"] == "no-store"
    return who


def test_exported_formulas_are_defused_in_csv_and_raw_in_json_and_pids_cannot_start_like_one(server):
    import csv
    import io

    assert httpx.post(server.url + "/api/studies", headers=BEARER, json={"protocol": SHEET}).status_code == 201
    who = finish_with_answer(server, "P-sheet-1", FORMULA)
    for table in ("trials", "participants"):
        text = httpx.get(server.url + f"/api/studies/sheet/export?format=csv&table={table}", headers=BEARER).text
        (row,) = csv.DictReader(io.StringIO(text))
        assert row["q_strategy"] == "'" + FORMULA, table
        assert row["participant_id"] == who
    raw = httpx.get(server.url + "/api/studies/sheet/export?format=json", headers=BEARER).json()
    assert raw["participants"][0]["answers"]["strategy"] == FORMULA
    codebook = httpx.get(server.url + "/api/studies/sheet/export?format=codebook", headers=BEARER).text
    assert "gets a leading `'`" in codebook

    for bad in ("@SUM(1+1)", "-2+3", "=1", "+1", "\tP", "\rP"):
        for field in ("pid", "panel_session", "panel_study"):
            body = {"pid": "P-ok"} | {field: bad}
            r = httpx.post(server.url + "/api/studies/sheet/participants", json=body, headers={"X-Forwarded-For": "10.7.0.2"})
            assert r.status_code == 422, (field, bad, r.text)
    assert httpx.post(server.url + "/api/studies/sheet/participants", json={"pid": "a@b-c"},
                      headers={"X-Forwarded-For": "10.7.0.3"}).status_code == 201


def test_the_play_page_checks_the_same_pid_rule_as_the_server():
    """webui/static/common.js PID_PATTERN against server/schemas.py PanelId, on the same ids."""
    from pydantic import TypeAdapter, ValidationError

    from server.schemas import PanelId

    source = (REPO / "webui" / "static" / "common.js").read_text()
    js = json.loads(re.search(r'export const PID_PATTERN = ("(?:[^"\\]|\\.)*");', source).group(1))
    adapter = TypeAdapter(PanelId)
    for pid in ("P001", "guest-ab12", "a@b.c", "x:y_z.1", "_x", ".x", ":x", "A" * 128,
                "@SUM(A1)", "-2+3", "=1", "+1", "\tP", "\rP", "", "a b", "A" * 129):
        try:
            adapter.validate_python(pid)
            server_ok = True
        except ValidationError:
            server_ok = False
        assert bool(re.fullmatch(js, pid)) == server_ok, pid
