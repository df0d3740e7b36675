"""Quotas across worker processes, and balanced assignment that stays atomic on PostgreSQL.

- `server.core.quotas.SharedBuckets` on a real SQLite file, spent from 4 processes at once, allows
  exactly its rate; its stale rows are pruned;
- against a real `vsearch serve --workers 2` on SQLite, one address gets the configured number
  of joins and of episodes (before: 10 -> 13 joins and 84 -> 115 big episodes going from 1
  worker to 2), each refusal a 429 with Retry-After;
- against `vsearch serve --workers 2` on a throwaway PostgreSQL server: the same quota holds, and
  40 simultaneous consents to a study of two conditions give 20 and 20 (the study row is locked
  with SELECT ... FOR UPDATE at consent: server/services/places.py).

Each client is an address of its own (uvicorn trusts X-Forwarded-For from the loopback).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from helpers import allowed_from_processes
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)
from sqlalchemy import select

from server.core.db import Database
from server.core.quotas import SharedBuckets
from server.testing import ServerProcess

TOKEN = "quotas-admin-token-of-24-chars-or-more"
ADMIN = {"Authorization": f"Bearer {TOKEN}"}
QUOTA = 20


def _spend(url: str, n: int, start, out) -> None:
    db = Database(url)
    buckets = SharedBuckets(db, "test", 30, period=3600)
    start.wait()
    out.put(sum(buckets.take("10.0.0.1") is None for _ in range(n)))
    db.dispose()


def test_shared_buckets_allow_exactly_their_rate_from_four_processes(tmp_path):
    url = f"sqlite:///{tmp_path / 'q.db'}"
    Database(url).upgrade()
    assert allowed_from_processes(_spend, (url, 20)) == 30  # 80 asked, 30 per hour allowed: not 30 per process


def test_a_refusal_says_when_and_stale_rows_are_pruned(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'q.db'}")
    db.upgrade()
    buckets = SharedBuckets(db, "short", 2, period=0.5)
    assert buckets.take("a") is None and buckets.take("a") is None
    wait = buckets.take("a")
    assert wait is not None and 0 < wait <= 0.25 + 1e-6  # one token comes back every 0.25 s
    buckets.take("b")
    assert buckets.rows() == 2
    time.sleep(0.6)
    assert buckets.take("c") is None  # a period later: a and b are full again, and deleted
    assert buckets.rows() == 1
    other = SharedBuckets(db, "other", 1, period=60)
    other.take("a")
    assert other.rows() == 1 and buckets.rows() == 1  # one quota's pruning leaves another's rows alone


def study(url: str, slug: str, extra: str = "") -> None:
    protocol = (f'slug = "{slug}"\nenv = "gaussian"\ngrid = [5, 5]\nn_examples = 0\npreview = false\n{extra}\n'
                "[trials]\ncount = 2\n")
    r = httpx.post(url + "/api/studies", json={"protocol": protocol}, headers=ADMIN, timeout=60)
    assert r.status_code == 201, r.text


def burst(n: int, call) -> Counter:
    """n calls at once (threads released together); the answers' status codes. Each 429 says when to retry."""
    barrier = threading.Barrier(n)

    def one(i: int) -> int:
        barrier.wait()
        r = call(i)
        assert r.status_code != 429 or int(r.headers["Retry-After"]) >= 1, r.headers
        return r.status_code

    with ThreadPoolExecutor(n) as pool:
        return Counter(pool.map(one, range(n)))


def check_quotas(server: ServerProcess) -> None:
    study(server.url, "quota-joins")
    with httpx.Client(base_url=server.url, headers={"X-Forwarded-For": "10.20.0.1"}, timeout=60) as http:
        joins = burst(2 * QUOTA, lambda i: http.post("/api/studies/quota-joins/participants",
                                                      json={"pid": f"P-quota-{i}"}))
        episodes = burst(2 * QUOTA, lambda i: http.post("/api/episodes", json={"env": "gaussian", "level": i}))
    # the quota as configured, within 10 % (a token comes back every 3 s while the burst runs)
    assert QUOTA <= joins[201] <= 1.1 * QUOTA and joins[201] + joins[429] == 2 * QUOTA, joins
    assert QUOTA <= episodes[201] <= 1.1 * QUOTA and episodes[201] + episodes[429] == 2 * QUOTA, episodes
    with httpx.Client(base_url=server.url, headers={"X-Forwarded-For": "10.20.0.2"}, timeout=60) as other:
        assert other.post("/api/episodes", json={"env": "gaussian", "level": 0}).status_code == 201  # its own quota


QUOTA_ENV = {"VSEARCH_JOINS_PER_CLIENT_PER_MINUTE": str(QUOTA), "VSEARCH_EPISODES_PER_MINUTE": str(QUOTA)}


def test_one_address_gets_its_quota_from_two_workers(tmp_path):
    with ServerProcess(f"sqlite:///{tmp_path / 'quotas.db'}", admin_token=TOKEN, log_path=tmp_path / "server.log",
                       workers=2, extra_env=QUOTA_ENV) as server:
        check_quotas(server)


@pytest.fixture
def pg_url(tmp_path, postgres, monkeypatch):  # noqa: F811
    monkeypatch.setenv("VSEARCH_DATA_DIR", str(tmp_path / "data"))
    return new_database(postgres)


def test_postgres_quotas_and_40_simultaneous_consents_balanced_20_20(tmp_path, pg_url):
    with ServerProcess(pg_url, admin_token=TOKEN, log_path=tmp_path / "server.log", workers=2,
                       extra_env=QUOTA_ENV) as server:
        check_quotas(server)
        study(server.url, "balanced-pg", '[[conditions]]\nname = "aid"\nvisited_aid = true\n'
                                         '[[conditions]]\nname = "plain"')
        tokens = []
        for i in range(40):  # joins first, from addresses of their own (each has 20 a minute)
            r = httpx.post(server.url + "/api/studies/balanced-pg/participants", json={"pid": f"P-pg-{i}"},
                           headers={"X-Forwarded-For": f"10.21.{i // 10}.{i % 10 + 1}"}, timeout=60)
            assert r.status_code == 201, r.text
            tokens.append(r.json()["token"])
        with httpx.Client(base_url=server.url, timeout=60) as http:
            answers = burst(40, lambda i: http.post("/api/session/consent", headers={
                "X-Participant-Token": tokens[i], "X-Forwarded-For": f"10.22.0.{i + 1}"}))
        assert answers == {200: 40}
        rows = httpx.get(server.url + "/api/studies/balanced-pg/export", params={"table": "participants"},
                         headers=ADMIN, timeout=60).json()["participants"]
        assert Counter(row["condition"] for row in rows) == {"aid": 20, "plain": 20}


def test_postgres_consent_is_atomic_under_40_threads_at_once(pg_url):
    """take_place itself, from 40 threads with a connection each (more at once than a server's request
    threads let through): conditions 20/20 and the pool's levels played evenly. Without the study row's
    FOR UPDATE, parallel consents read the same counts and pick the same condition and levels."""
    from server.core import models
    from server.services.places import take_place
    from server.services.study_store import create_study
    from studies.assignment import new_order_seed

    db = Database(pg_url)
    db.upgrade()
    text = ('slug = "atomic"\nenv = "gaussian"\ngrid = [5, 5]\nn_examples = 0\npreview = false\n'
            '[[conditions]]\nname = "aid"\nvisited_aid = true\n[[conditions]]\nname = "plain"\n'
            "[trials]\ncount = 2\npool = 8\n")
    with db.session() as session:
        study_id = create_study(db, session, text).id
        with db.transaction(session):
            ids = []
            for i in range(40):
                p = models.Participant(id=models.new_id(), study_id=study_id, pid=f"P-{i}", token=f"token-{i}",
                                       order_seed=new_order_seed(), phase="consent", status=models.Status.ACTIVE,
                                       created_at=models.utcnow(), seen_at=models.utcnow())
                session.add(p)
                ids.append(p.id)
    barrier = threading.Barrier(40)

    def consent(pid: str) -> str | None:
        with db.session() as session:
            participant, study = session.get(models.Participant, pid), session.get(models.Study, study_id)
            barrier.wait()
            return take_place(db, session, participant, study)

    with ThreadPoolExecutor(40) as pool:
        assert list(pool.map(consent, ids)) == [None] * 40
    with db.session() as session:
        rows = session.scalars(select(models.Participant).where(models.Participant.study_id == study_id)).all()
        assert Counter(p.condition for p in rows) == {"aid": 20, "plain": 20}
        assert set(Counter(level for p in rows for level in p.trial_levels).values()) == {10}  # 40 x 2 over 8
    db.dispose()
