"""Anonymous-flood benchmark: study participants' step latency, worker memory, the admin's evaluation wait
and per-address quotas while anonymous clients flood `vsearch serve`, each beside an unattacked
baseline measured in the same run.

For each worker count (`--workers 1,2`) a real `vsearch serve` (default settings) is started on a fresh
SQLite file, with a study on gaussian 10x10. `--players` study participants (join, consent, play trial
after trial over keep-alive sockets at a human pace) step through each phase of `--seconds`:

- baseline       no attack
- flood-one      40 concurrent anonymous clients in a loop POST /api/episodes on 20x20 grids (no agent, no
                 token) from one address, stepping each episode they get 5 times
- flood-rotating the same from a new address (X-Forwarded-For, which the server trusts from the loopback)
                 on every request

The attackers run in a process of their own, 40 keep-alive connections on one asyncio thread. Through each phase the RSS of every worker process is sampled
every 0.1 s; `--settle` seconds after each flood it is read again (memory given back). Then:

- eval           the admin's study evaluation on an idle server (baseline), then again once anonymous
                 spatial evaluations from rotating addresses have filled the queue (503): how long each
                 waits before it starts (polled every 50 ms)
- quotas         one address asks for 2x its quota of joins and of episodes at once (the defaults: 120
                 joins and 60 episodes a minute): how many it got

    python benchmarks/anonymous_flood.py [--workers 1,2] [--seconds 8] [--players 10] [--think-ms 100]
                                         [--settle 5] [--attacker-nice 0] [--phases a,b] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import random
import shutil
import sys
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from serve_load import RawConnection, pct, stop_attacker  # noqa: E402

from server.core.settings import Settings  # noqa: E402
from server.testing import ServerProcess, child_pids, rss_bytes  # noqa: E402

ADMIN_TOKEN = "flood-admin-token-of-24-chars-or-more"
ADMIN = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
LEVEL = 1_000_000_000
MOVES = ("UP", "DOWN", "LEFT", "RIGHT")
PROTOCOL = ('slug = "flood"\nenv = "gaussian"\ngrid = [10, 10]\nn_examples = 0\npreview = false\n'
            "[trials]\ncount = 20\npool = 20\nstep_limit = 60\n")


def random_ip(rng: random.Random) -> str:
    return f"10.{rng.randrange(1, 200)}.{rng.randrange(256)}.{rng.randrange(1, 255)}"


# ---- the attack (a process of its own) -----------------------------------------------------------------
class Client(RawConnection):
    """A keep-alive connection that says which client address it is (X-Forwarded-For), changeable per request."""

    def __init__(self, host: str, port: int, ip: str):
        super().__init__(host, port)
        self.ip, self.token = ip, None

    def extra_headers(self) -> str:
        token = f"X-Participant-Token: {self.token}\r\n" if self.token else ""
        return f"X-Forwarded-For: {self.ip}\r\n{token}"


def attack(url: str, rotating: bool, nice: int, stop, out) -> None:
    """40 concurrent clients on one asyncio thread (raw keep-alive sockets: an attacker's own CPU per request
    stays small, so on a small machine it does not starve the participants' client instead of the server)."""
    if nice:
        os.nice(nice)
    host, port = url.split("//")[1].split(":")

    async def run(i: int) -> None:
        rng = random.Random(i)
        conn = Client(host, int(port), "10.250.0.1")
        while not stop.is_set():
            if rotating:
                conn.ip = random_ip(rng)
            try:
                status, body = await conn.request("POST", "/api/episodes", {
                    "env": "gaussian", "grid": 20, "level": LEVEL + rng.randrange(10**6)})
                out.put(status)
                if status == 201:
                    for seq in range(1, 6):
                        await conn.request("POST", f"/api/episodes/{body['id']}/steps",
                                           {"seq": seq, "action": rng.choice(MOVES)})
                else:
                    await asyncio.sleep(0.05)  # a flood ignores Retry-After, but does not spin on one core
            except ConnectionError:
                out.put("connection lost")
                await asyncio.sleep(0.05)
        await conn.close()

    async def main() -> None:
        await asyncio.gather(*(run(i) for i in range(40)))

    asyncio.run(main())


# ---- the participants ----------------------------------------------------------------------------------
async def participants(url: str, n: int, seconds: float, think_s: float, tag: str) -> tuple[list[float], Counter]:
    host, port = url.split("//")[1].split(":")
    lat: list[float] = []
    errors: Counter = Counter()
    deadline = time.monotonic() + seconds

    async def begin(p: Client, k: int) -> int | None:
        """Join as a new participant, consent and open a trial: its step count, or None."""
        p.token = None
        status, body = await p.request("POST", "/api/studies/flood/participants", {"pid": f"P-{tag}-{p.ip}-{k}"})
        if status != 201:
            errors[f"join {status}"] += 1
            return None
        p.token = body["token"]
        await p.request("POST", "/api/session/consent", {})
        await p.request("POST", "/api/session/instructions", {})
        status, body = await p.request("POST", "/api/session/episode", {})
        return body["step"] if status == 200 else None

    async def one(i: int) -> None:
        p = Client(host, int(port), f"10.255.{i // 200}.{i % 200 + 1}")
        rng = random.Random(i)
        seq, k = None, 0
        while time.monotonic() < deadline:
            try:
                if seq is None:
                    k += 1
                    seq = await begin(p, k)
                    if seq is None:
                        await asyncio.sleep(1)
                        continue
                await asyncio.sleep(rng.uniform(0.5, 1.5) * think_s)
                t = time.perf_counter()
                status, body = await p.request("POST", "/api/session/steps", {"seq": seq + 1, "action": rng.choice(MOVES)})
                lat.append(time.perf_counter() - t)
                if status != 200:
                    errors[f"step {status}"] += 1
                    seq = None
                    continue
                seq += 1
                if body.get("done"):
                    await p.request("POST", "/api/session/next", {})
                    status, body = await p.request("POST", "/api/session/episode", {})
                    seq = body["step"] if status == 200 else None
            except ConnectionError:
                errors["connection lost"] += 1
                seq = None
        await p.close()

    await asyncio.gather(*(one(i) for i in range(n)))
    return lat, errors


# ---- memory --------------------------------------------------------------------------------------------
def worker_pids(server: ServerProcess, workers: int) -> list[int]:
    if workers == 1:
        return [server.pid]
    return [c for c in child_pids(server.pid) if b"resource_tracker" not in Path(f"/proc/{c}/cmdline").read_bytes()]


class RssSampler(threading.Thread):
    """The peak RSS of the busiest worker process."""

    def __init__(self, pids: list[int]):
        super().__init__(daemon=True)
        self.pids, self.peak, self.stop = pids, 0, threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                self.peak = max([self.peak] + [rss_bytes(p) for p in self.pids])
            except OSError:
                pass
            time.sleep(0.1)


def busiest(pids: list[int]) -> int:
    return max(rss_bytes(p) for p in pids)


def run_phase(name: str, server: ServerProcess, pids: list[int], args, rotating: bool | None) -> dict:
    ctx = multiprocessing.get_context("spawn")
    stop, out = ctx.Event(), ctx.Queue()
    proc = None
    if rotating is not None:
        proc = ctx.Process(target=attack, args=(server.url, rotating, args.attacker_nice, stop, out), daemon=True)
        proc.start()
        time.sleep(1.0)  # let the flood get going before measuring
    sampler = RssSampler(pids)
    sampler.start()
    lat, errors = asyncio.run(participants(server.url, args.players, args.seconds, args.think_ms / 1000, name))
    sampler.stop.set()
    sampler.join()
    answers = stop_attacker(proc, stop, out, join_s=60)
    time.sleep(args.settle)
    live = httpx.get(server.url + "/api/admin/stats", headers=ADMIN, timeout=60).json()["live"]
    return {"phase": name, "steps": len(lat), "p50_ms": 1e3 * pct(lat, 50), "p95_ms": 1e3 * pct(lat, 95),
            "participant_errors": dict(errors), "attack_answers": dict(answers),
            "rss_peak_mb": sampler.peak / 2**20, "rss_after_mb": busiest(pids) / 2**20,
            "live_mb": live["bytes"] / 2**20, "anonymous_live_mb": live.get("anonymous_bytes", float("nan")) / 2**20}


# ---- the evaluation lanes ------------------------------------------------------------------------------
def admin_wait(http: httpx.Client, give_up_s: float = 120.0) -> float | None:
    """Seconds from queueing an admin study evaluation until it starts (then waits for it to finish);
    None if it has not started after `give_up_s`."""
    asked = time.monotonic()
    r = http.post("/api/admin/studies/flood/evaluations", json={"agent": "exhaustive", "runs": 1}, headers=ADMIN)
    r.raise_for_status()
    job = r.json()["id"]
    waited = None
    while True:
        status = http.get(f"/api/evaluations/{job}", headers=ADMIN).json()["status"]
        if status != "queued" and waited is None:
            waited = time.monotonic() - asked
        if status in ("done", "failed"):
            return waited
        if waited is None and time.monotonic() - asked > give_up_s:
            return None
        time.sleep(0.05)


def eval_phase(server: ServerProcess) -> dict:
    rng = random.Random(9)
    with httpx.Client(base_url=server.url, timeout=60) as http:
        baseline = admin_wait(http)
        answers: Counter = Counter()
        retry_after = None
        for _ in range(200):  # anonymous spatial evaluations until the queue says it is full
            r = http.post("/api/evaluations", json={"env": "gaussian", "agent": "spatial", "episodes": 100, "runs": 3},
                          headers={"X-Forwarded-For": random_ip(rng)})
            answers[r.status_code] += 1
            if r.status_code == 503:
                retry_after = int(r.headers["Retry-After"])
                break
        flooded = admin_wait(http)
        return {"admin_wait_idle_s": baseline, "admin_wait_full_queue_s": flooded, "anonymous_answers": dict(answers),
                "retry_after_s": retry_after}


def quota_phase(server: ServerProcess) -> dict:
    settings = Settings()
    out = {}
    for name, quota, call in (
            ("joins", settings.joins_per_client_per_minute,
             lambda http, i: http.post("/api/studies/flood/participants", json={"pid": f"P-quota-{i}"})),
            ("episodes", settings.episodes_per_minute,
             lambda http, i: http.post("/api/episodes", json={"env": "gaussian", "level": LEVEL + i}))):
        with httpx.Client(base_url=server.url, headers={"X-Forwarded-For": f"10.251.0.{len(out) + 1}"},
                          timeout=120) as http:
            barrier = threading.Barrier(min(64, 2 * quota))

            def one(i: int, barrier=barrier, call=call, http=http) -> int:
                if i < barrier.parties:
                    barrier.wait()
                return call(http, i).status_code

            started = time.monotonic()
            with ThreadPoolExecutor(barrier.parties) as pool:
                codes = Counter(pool.map(one, range(2 * quota)))
            elapsed = time.monotonic() - started
        got = codes.get(201, 0)
        # a bucket refills while the burst runs: the configured figure is the quota plus that refill
        configured = quota + quota / 60 * elapsed
        out[name] = {"quota": quota, "asked": 2 * quota, "got": got, "seconds": elapsed, "configured": configured,
                     "ratio": got / configured, "answers": dict(codes)}
    return out


def run_server(workers: int, args, tmp: Path) -> dict:
    server = ServerProcess(f"sqlite:///{tmp / f'flood-{workers}.db'}", admin_token=ADMIN_TOKEN,
                           log_path=tmp / f"server-{workers}.log", workers=workers)
    with server:
        r = httpx.post(server.url + "/api/studies", json={"protocol": PROTOCOL}, headers=ADMIN, timeout=60)
        r.raise_for_status()
        pids = worker_pids(server, workers)
        asyncio.run(participants(server.url, args.players, 2.0, args.think_ms / 1000, "warm"))
        idle = busiest(pids) / 2**20
        rows = []
        for name, rotating in (("baseline", None), ("flood-one", False), ("flood-rotating", True)):
            if name not in args.phases:
                continue
            print(f"{workers} worker(s): phase {name} ...", file=sys.stderr, flush=True)
            rows.append(run_phase(name, server, pids, args, rotating))
        print(f"{workers} worker(s): evaluations ...", file=sys.stderr, flush=True)
        evals = eval_phase(server) if "eval" in args.phases else None
        print(f"{workers} worker(s): quotas ...", file=sys.stderr, flush=True)
        quotas = quota_phase(server) if "quotas" in args.phases else {}
        log = server.log_path.read_text(errors="replace")
    return {"workers": workers, "idle_rss_mb": idle, "live_cap_mb": Settings().live_bytes / 2**20, "phases": rows,
            "evaluations": evals, "quotas": quotas, "tracebacks": log.count("Traceback")}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--seconds", type=float, default=8.0, help="measured seconds per phase")
    parser.add_argument("--players", type=int, default=10)
    parser.add_argument("--think-ms", type=float, default=100.0, help="mean pause between a participant's steps")
    parser.add_argument("--settle", type=float, default=5.0, help="seconds after a flood before RSS is read again")
    parser.add_argument("--attacker-nice", type=int, default=0,
                        help="run the attack process this much nicer than the server (0: the same priority; on a "
                             "small shared machine the attackers' own CPU otherwise competes with the server's)")
    parser.add_argument("--phases", default="baseline,flood-one,flood-rotating,eval,quotas")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    args.phases = set(args.phases.split(",")) | {"baseline"}
    tmp = Path(tempfile.mkdtemp(prefix="vsearch-flood-"))
    results = [run_server(int(w), args, tmp) for w in args.workers.split(",") if w]
    shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for res in results:
        base = res["phases"][0]
        goal_p95 = max(50.0, 2 * base["p95_ms"])
        goal_rss = 1.3 * res["live_cap_mb"] + res["idle_rss_mb"]
        print(f"\n{res['workers']} worker(s), {args.players} participants, think {args.think_ms:.0f} ms, "
              f"{args.seconds:.0f} s a phase; idle worker RSS {res['idle_rss_mb']:.0f} MB, live-engine cap "
              f"{res['live_cap_mb']:.0f} MB; goals: p95 <= {goal_p95:.0f} ms, RSS <= {goal_rss:.0f} MB")
        print(f"{'phase':<16}{'steps':>6}{'p50 ms':>8}{'p95 ms':>8}{'x base':>8}{'RSS peak':>10}{'after':>7}"
              f"{'live MB':>9}{'anon MB':>9}  attack answers | participant errors")
        for r in res["phases"]:
            answers = ", ".join(f"{k}: {v}" for k, v in sorted(r["attack_answers"].items())) or "-"
            errors = ", ".join(f"{k}: {v}" for k, v in sorted(r["participant_errors"].items())) or "-"
            print(f"{r['phase']:<16}{r['steps']:>6}{r['p50_ms']:>8.1f}{r['p95_ms']:>8.1f}"
                  f"{r['p95_ms'] / base['p95_ms']:>8.2f}{r['rss_peak_mb']:>10.0f}{r['rss_after_mb']:>7.0f}"
                  f"{r['live_mb']:>9.0f}{r['anonymous_live_mb']:>9.0f}  {answers} | {errors}")
        e = res["evaluations"]
        if e is not None:
            flooded = e["admin_wait_full_queue_s"]
            flooded = "not within 120" if flooded is None else f"{flooded:.2f}"
            print(f"admin study evaluation starts after {e['admin_wait_idle_s']:.2f} s on an idle queue, "
                  f"{flooded} s behind a full anonymous queue (anonymous answers "
                  f"{e['anonymous_answers']}, Retry-After {e['retry_after_s']} s); goal: within 5 s")
        for name, q in res["quotas"].items():
            print(f"quota {name}: asked {q['asked']} at once from one address over {q['seconds']:.1f} s, got "
                  f"{q['got']}; configured {q['quota']} a minute in a burst, {q['configured']:.1f} with the refill "
                  f"meanwhile ({q['ratio']:.2f}x; goal within 10 %)")
        print(f"server log: {res['tracebacks']} tracebacks")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
