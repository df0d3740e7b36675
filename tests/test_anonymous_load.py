"""Participants first under anonymous load.

- the live-engine cache keeps a share for participants: a flood of anonymous engines evicts its own,
  never a participant's active engine; a finished or idle one may go, anonymous ones first;
- against a real `vsearch serve`: anonymous grids above 10x10 spend a per-address byte budget (429 with
  Retry-After beyond; the admin token is exempt, a 10x10 grid costs nothing), and after a flood of 20x20
  episodes from rotating addresses a participant still steps on its own cached engine (no rebuild:
  its engine was never evicted) while the anonymous engines stay within their share;
- the agent pool is replaced once it has run its jobs, or once a process passes the memory mark.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import httpx
import pytest

from server.core.live import LiveEpisodes, engine_nbytes, new_engine
from server.core.settings import Settings
from server.services.compute import AgentPool
from server.testing import ServerProcess
from vsearch_core.envs.specs import make_spec

TOKEN = "anon-load-admin-token-of-24-chars-or-more"
ADMIN = {"Authorization": f"Bearer {TOKEN}"}
LEVEL = 1_000_000_000
SPEC = make_spec("gaussian", (5, 5))


def engine():
    return new_engine(SPEC, LEVEL)


def test_anonymous_engines_fill_only_their_share_and_never_evict_an_active_participant():
    size = engine_nbytes(engine())
    lives = LiveEpisodes(100, max_bytes=10 * size, participant_share=0.5, active_s=600)
    for i in range(4):
        lives.put(f"p{i}", engine(), "trial")
    for i in range(50):  # a flood of anonymous episodes
        lives.put(f"a{i}", engine(), "api")
    stats = lives.stats()
    assert all(lives.get(f"p{i}") is not None for i in range(4))  # every participant kept its engine
    assert stats["anonymous_bytes"] <= 5 * size and stats["anonymous_engines"] == 5  # half of the cap
    assert lives.get("a49") is not None and lives.get("a0") is None  # the newest anonymous ones stay
    for i in range(4, 10):  # participants may use the whole cap: anonymous engines make way
        lives.put(f"p{i}", engine(), "practice")
    assert all(lives.get(f"p{i}") is not None for i in range(10))
    assert lives.stats()["anonymous_engines"] == 0
    lives.put("p10", engine(), "trial")  # over the cap with only active participants: none is evicted
    assert len(lives) == 11


def test_finished_or_idle_participant_engines_may_go_active_ones_never():
    size = engine_nbytes(engine())
    lives = LiveEpisodes(100, max_bytes=3 * size, participant_share=0.5, active_s=600)
    lives.put("idle", engine(), "trial")
    lives.put("done", engine(), "trial")
    lives.put("active", engine(), "trial")
    lives.get("idle").used -= 601  # not looked up for over live_active_s
    lives.get("done").engine.done[0] = True
    lives.put("new", engine(), "trial")
    assert lives.get("idle") is None and lives.get("active") is not None and lives.get("new") is not None
    lives.put("new2", engine(), "trial")
    assert lives.get("done") is None and lives.get("active") is not None


def test_without_a_kind_an_entry_counts_as_a_participants_until_its_episode_says():
    lives = LiveEpisodes(100, max_bytes=None, participant_share=0.5)
    assert lives.entry("x").participant  # never evicted as anonymous before it is known
    assert not lives.entry("x", "api").participant and lives.entry("x").participant is False


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("anon")
    env = {"VSEARCH_BIG_EPISODE_BYTES_PER_MINUTE": str(100 * 2**20), "VSEARCH_LIVE_BYTES": str(200 * 2**20),
           "VSEARCH_EPISODES_PER_MINUTE": "1000"}
    with ServerProcess(f"sqlite:///{tmp / 'anon.db'}", admin_token=TOKEN, log_path=tmp / "server.log",
                       extra_env=env) as s:
        yield s


def test_big_anonymous_grids_spend_a_per_address_byte_budget(server):
    size = engine_nbytes(new_engine(make_spec("gaussian", (20, 20)), LEVEL))
    allowed = int(100 * 2**20 // size)
    with httpx.Client(base_url=server.url, headers={"X-Forwarded-For": "10.30.0.1"}, timeout=60) as http:
        answers = [http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL + i, "grid": 20})
                   for i in range(allowed + 3)]
        codes = [r.status_code for r in answers]
        assert codes[:allowed] == [201] * allowed and codes[allowed:] == [429] * 3, codes
        refusal = answers[-1]
        assert int(refusal.headers["Retry-After"]) >= 1 and "MB of live engines a minute" in refusal.json()["detail"]
        assert http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL, "grid": 10}).status_code == 201
    with httpx.Client(base_url=server.url, headers={"X-Forwarded-For": "10.30.0.1", **ADMIN}, timeout=60) as admin:
        assert admin.post("/api/episodes", json={"env": "gaussian", "level": LEVEL, "grid": 20}).status_code == 201


def test_a_flood_of_big_anonymous_episodes_never_evicts_a_participant(server):
    protocol = ('slug = "flooded"\nenv = "gaussian"\ngrid = [20, 20]\nn_examples = 0\npreview = false\n'
                "[trials]\ncount = 2\n")
    assert httpx.post(server.url + "/api/studies", json={"protocol": protocol}, headers=ADMIN,
                      timeout=60).status_code == 201
    with httpx.Client(base_url=server.url, headers={"X-Forwarded-For": "10.31.0.1"}, timeout=60) as person:
        token = person.post("/api/studies/flooded/participants", json={"pid": "P-flood"}).json()["token"]
        h = {"X-Participant-Token": token}
        assert person.post("/api/session/consent", headers=h).status_code == 200
        person.post("/api/session/instructions", headers=h)
        opened = person.post("/api/session/episode", headers=h)
        assert opened.status_code == 200, opened.text
        for i in range(40):  # 40 addresses, each well within its own budget: 800 MB asked of a 200 MB cache
            r = httpx.post(server.url + "/api/episodes", json={"env": "gaussian", "level": LEVEL + i, "grid": 20},
                           headers={"X-Forwarded-For": f"10.32.{i}.1"}, timeout=60)
            assert r.status_code == 201, r.text
        stats = httpx.get(server.url + "/api/admin/stats", headers=ADMIN, timeout=60).json()["live"]
        assert stats["anonymous_bytes"] <= stats["max_bytes"] * 0.5
        assert stats["evicted"] > 0  # anonymous engines made way for each other
        assert stats["participant_engines"] == 1  # the participant's engine stayed cached through the flood
        step = person.post("/api/session/steps", headers=h, json={"seq": 1, "action": "DOWN"})
        assert step.status_code == 200, step.text


def _pool(**settings) -> AgentPool:
    pool = AgentPool(Settings(database_url="sqlite:///:memory:", agent_workers=2, **settings), Path("."))
    pool._executor = SimpleNamespace(_processes={}, shutdown=lambda wait: None)  # a pool without processes
    return pool


def test_the_agent_pool_is_replaced_after_its_jobs_or_above_the_memory_mark(monkeypatch):
    pool = _pool(agent_jobs_per_process=2, agent_max_rss=0)
    executor = pool._executor
    for _ in range(3):
        pool._retire_if_worn(executor, job=True)
        assert pool._executor is executor
    pool._retire_if_worn(executor, job=True)  # the 4th job of 2 processes x 2
    assert pool._executor is None and pool.recycled == 1

    import server.services.compute as compute

    pool = _pool(agent_jobs_per_process=0, agent_max_rss=100 * 2**20)
    executor = pool._executor
    executor._processes = {11: None, 12: None}
    monkeypatch.setattr(compute, "_rss", lambda pid: 50 * 2**20)
    pool._retire_if_worn(executor)
    assert pool._executor is executor
    monkeypatch.setattr(compute, "_rss", lambda pid: 150 * 2**20 if pid == 12 else 50 * 2**20)
    pool._retire_if_worn(executor)
    assert pool._executor is None and pool.recycled == 1


def test_a_client_refused_its_byte_budget_is_refused_before_routing_and_other_bodies_pass_unchanged(tmp_path):
    """routers.episodes.KnownRefusals (run by the concurrency limit before routing): a refused client's
    20x20 ask is answered from memory; its 10x10 ask, a malformed body and an oversized one go on to the
    route with every byte the client sent."""
    import asyncio
    import concurrent.futures
    import json

    from server.api.routers.episodes import PEEK_BYTES, KnownRefusals
    from server.core.db import Database
    from server.core.live import spec_nbytes
    from server.core.quotas import SharedBuckets

    db = Database(f"sqlite:///{tmp_path / 'k.db'}")
    db.upgrade()
    size = spec_nbytes(make_spec("gaussian", (20, 20)))
    episodes, big = SharedBuckets(db, "episodes", 60), SharedBuckets(db, "big-episode-bytes", size)
    known = KnownRefusals(episodes, big, Settings())
    assert big.take("10.40.0.1", size) is None and big.take("10.40.0.1", size) is not None  # now refused

    def ask(client: str, body: bytes, chunk: int = 1 << 20):
        parts = [body[i:i + chunk] for i in range(0, len(body), chunk)] or [b""]
        messages = [{"type": "http.request", "body": part, "more_body": i < len(parts) - 1} for i, part in enumerate(parts)]

        async def receive():
            return messages.pop(0)

        async def run():
            refusal, replay = await known(client, receive)
            seen = b""
            while refusal is None:
                message = await replay()
                seen += message["body"]
                if not message["more_body"]:
                    break
            return refusal, seen

        # a thread of its own: the browser tests leave an event loop running on this one (Playwright's sync API)
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            return pool.submit(lambda: asyncio.run(run())).result()

    big20 = json.dumps({"env": "gaussian", "grid": 20, "level": LEVEL}).encode()
    refusal, _ = ask("10.40.0.1", big20)
    assert refusal is not None and refusal.status == 429 and refusal.retry_after >= 1
    assert "MB of live engines a minute" in refusal.detail
    for body in (json.dumps({"env": "gaussian", "grid": 10, "level": LEVEL}).encode(), b"{not json",
                 json.dumps({"env": "gaussian", "grid": 20, "level": LEVEL, "pad": "x" * 2 * PEEK_BYTES}).encode()):
        assert ask("10.40.0.1", body, chunk=1000) == (None, body)
    assert ask("10.40.0.2", big20) == (None, big20)  # another address: nothing refused, nothing read early
    for _ in range(60):
        episodes.take("10.40.0.3")
    assert episodes.take("10.40.0.3") is not None
    refusal, _ = ask("10.40.0.3", json.dumps({"env": "gaussian", "level": LEVEL}).encode())
    assert refusal is not None and "too many episodes" in refusal.detail
    db.dispose()
