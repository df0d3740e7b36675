"""The per-request rate limit, shared by every worker through a memory-mapped file.

- `server.core.shared_buckets.FileBuckets` on one file, spent from 4 processes at once, allows
  exactly its rate (not 4 times it); a refusal says when, tokens come back at the rate, keys in
  other slots keep their own buckets, a reopened file keeps its counts and a half-made one is
  started afresh; where no file can be made, each process counts for itself;
- against a real `vsearch serve --workers 2`, a burst from one address on many connections gets
  the configured burst plus what refills while it runs, within 10 %, and 429 + Retry-After beyond
  (each worker counting for itself gave twice that).

Each client is an address of its own (uvicorn trusts X-Forwarded-For from the loopback).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor

import httpx
from helpers import allowed_from_processes

from server.core.limits import Buckets
from server.core.shared_buckets import HEADER_BYTES, FileBuckets, bucket_file, shared_buckets
from server.testing import ServerProcess, clients_on_each_worker


def _spend(path: str, n: int, start, out) -> None:
    buckets = FileBuckets(path, 30, period=3600)
    start.wait()
    out.put(sum(buckets.take("10.0.0.1") is None for _ in range(n)))


def test_file_buckets_allow_exactly_their_rate_from_four_processes(tmp_path):
    path = str(tmp_path / "rates.buckets")
    assert allowed_from_processes(_spend, (path, 200)) == 30  # 800 asked, 30 per hour allowed: not 30 per process


def keys_in_other_slots(buckets: FileBuckets, n: int) -> list[str]:
    keys, slots = [], set()
    for i in range(10 * n):
        key = f"10.1.0.{i}"
        if buckets.slot(key) not in slots:
            keys.append(key)
            slots.add(buckets.slot(key))
        if len(keys) == n:
            return keys
    raise AssertionError("no free slots")


def test_a_refusal_says_when_and_tokens_come_back_at_the_rate(tmp_path):
    buckets = FileBuckets(tmp_path / "r.buckets", 4, period=1.0)
    a, b = keys_in_other_slots(buckets, 2)
    assert [buckets.take(a) for _ in range(4)] == [None] * 4
    wait = buckets.take(a)
    assert wait is not None and 0 < wait <= 0.25 + 1e-6  # one token comes back every 0.25 s
    assert buckets.take(b) is None  # another slot, another bucket
    time.sleep(0.3)
    assert buckets.take(a) is None and buckets.take(a) is not None


def test_a_reopened_file_keeps_its_counts_and_a_half_made_one_starts_afresh(tmp_path):
    path = tmp_path / "r.buckets"
    first = FileBuckets(path, 3, period=3600)
    assert [first.take("k") for _ in range(3)] == [None] * 3
    first.close()
    again = FileBuckets(path, 3, period=3600)
    assert again.take("k") is not None  # a restarted worker cannot refill a client
    assert again.slot("k") == FileBuckets(path, 3, period=3600).slot("k")  # one salt per file
    again.close()
    with open(path, "r+b") as f:  # a process that died before writing the header
        f.write(b"\0" * HEADER_BYTES)
    fresh = FileBuckets(path, 3, period=3600)
    assert fresh.take("k") is None


def test_without_a_file_each_process_counts_for_itself(tmp_path):
    assert isinstance(shared_buckets(tmp_path / "missing-dir" / "r.buckets", 5, 1.0), Buckets)
    assert isinstance(shared_buckets(bucket_file(tmp_path), 5, 1.0), FileBuckets)


RATE = 5  # requests a second per client, in bursts of 2 * RATE
TOKEN = "shared-buckets-admin-token-of-24-chars"


def test_one_address_gets_the_configured_request_rate_from_two_workers(tmp_path):
    env = {"VSEARCH_REQUESTS_PER_SECOND": str(RATE), "VSEARCH_REFUSAL_DELAY_S": "0",  # counted here, not slowed
           "VSEARCH_AGENT_WORKERS": "0", "VSEARCH_AGENT_PREWARM": "false"}
    with ServerProcess(f"sqlite:///{tmp_path / 'rate.db'}", admin_token=TOKEN, log_path=tmp_path / "server.log",
                       workers=2, extra_env=env) as server:
        clients = clients_on_each_worker(server, per_worker=8)
        per_client = 25
        barrier = threading.Barrier(len(clients))

        def hammer(http: httpx.Client) -> tuple[Counter, float, float]:
            codes: Counter = Counter()
            barrier.wait()
            first = time.monotonic()
            for _ in range(per_client):
                r = http.get("/api/health", headers={"X-Forwarded-For": "10.30.0.1"})
                assert r.status_code != 429 or int(r.headers["Retry-After"]) >= 1, r.headers
                codes[r.status_code] += 1
            return codes, first, time.monotonic()

        with ThreadPoolExecutor(len(clients)) as pool:
            results = list(pool.map(hammer, clients))
        for http in clients:
            http.close()
        codes = sum((c for c, _, _ in results), Counter())
        elapsed = max(end for _, _, end in results) - min(first for _, first, _ in results)
        allowed = 2 * RATE + elapsed * RATE  # the burst, and what came back while the burst ran
        print(f"{len(clients) * per_client} requests from one address on 8 connections to each of 2 workers in "
              f"{elapsed:.2f} s: {dict(codes)}; configured {allowed:.1f}")
        assert set(codes) == {200, 429} and sum(codes.values()) == len(clients) * per_client
        assert 2 * RATE <= codes[200] <= 1.1 * allowed, (codes, elapsed)
        # another address has its own bucket
        assert httpx.get(server.url + "/api/health", headers={"X-Forwarded-For": "10.30.0.2"}).status_code == 200


def test_a_refused_client_waits_for_its_answer_as_long_as_it_is_told_to_wait(tmp_path):
    """The 429 of a client past its request rate comes after `refusal_delay_s` (here 0.5 s, under its
    Retry-After of 1 s), so a flood that ignores Retry-After is slowed to its connections' count a second."""
    from fastapi.testclient import TestClient

    from server.api.main import create_app
    from server.core.settings import Settings

    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'delay.db'}", admin_token=TOKEN,
                              requests_per_second=5, refusal_delay_s=0.5, create_demo=False))
    with TestClient(app) as c:
        for _ in range(100):  # the burst of 10, and what refills while a slow machine sends it
            asked = time.monotonic()
            refused = c.get("/api/health")
            waited = time.monotonic() - asked
            if refused.status_code != 200:
                break
        assert refused.status_code == 429 and int(refused.headers["Retry-After"]) == 1
        assert waited >= 0.45, waited  # it waited for its answer (a lower bound: a loaded machine only adds)
