"""Abuse benchmark (issue 14): 10 players' step latency while the server is attacked, against the
unattacked baseline measured in the same run, and the worker's resident memory through the floods.

A real `vsearch serve` (default settings, 1 worker) is started on a fresh SQLite file. Ten
players step their own episodes over raw keep-alive sockets at a human-like pace. Each
phase runs the players for `--seconds` while one attack runs from separate processes
(so the attackers' CPU is not the players' GIL):

- baseline      no attack
- 404-churn     steps to made-up episode ids, as fast as 4 connections go
- idle-conns    `--idle` idle and slowloris connections, reopened as the server closes them
- agent-flood   8 clients in a loop POST /api/episodes {"agent": "spatial"} (a new address each time)
- cheap-flood   control for agent-flood: the same clients and pace, but every request is a 422 that
                costs only its handling (what part of the agent flood's cost is request handling)
- grid32-flood  POST /api/episodes terrain grid 32 with the admin token (anonymous ones are refused)
- zip-bomb      a 2 MB checkpoint expanding to a 2 GB tensor, uploaded in a loop with the admin token,
                and 16 MB uploads without it
- eval-flood    anonymous POST /api/evaluations (spatial, 100 episodes x 5 runs) from new addresses,
                beside one admin spatial evaluation that runs through the phase

Per phase it prints the players' step p50/p95/p99 and the answers the attack got, and the
peak RSS of the worker process (and of its agent processes) sampled every 0.1 s.

    python benchmarks/abuse.py [--seconds 8] [--players 10] [--think-ms 100] [--idle 2000] [--attacker-nice 0]
                               [--workers 1] [--phases a,b] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import random
import resource
import shutil
import socket
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import httpx

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from serve_load import RawConnection as _RawConnection  # noqa: E402
from serve_load import pct, stop_attacker  # noqa: E402

from server.testing import ServerProcess, bomb_checkpoint, child_pids, rss_bytes  # noqa: E402

ADMIN_TOKEN = "abuse-admin-token-of-24-chars-or-more"
ADMIN = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
LEVEL = 1_000_000_000
MOVES = ("UP", "DOWN", "LEFT", "RIGHT")
PHASES = ("baseline", "404-churn", "idle-conns", "agent-flood", "cheap-flood", "grid32-flood", "zip-bomb",
          "eval-flood")


def random_ip(rng: random.Random) -> str:
    return f"10.{rng.randrange(256)}.{rng.randrange(256)}.{rng.randrange(1, 255)}"


# ---- attacks (each runs in its own process until `stop` is set) ----------------------------------
def _threads(n: int, fn, stop, out) -> None:
    threads = [threading.Thread(target=fn, args=(i, stop, out), daemon=True) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def attack_churn(url: str, stop, out) -> None:
    def run(i, stop, out):
        with httpx.Client(base_url=url, timeout=30) as c:
            k = 0
            while not stop.is_set():
                k += 1
                try:
                    out.put(c.post(f"/api/episodes/made-up-{i}-{k}/steps", json={"seq": 1, "action": "UP"}).status_code)
                except httpx.HTTPError as err:
                    out.put(type(err).__name__)
    _threads(4, run, stop, out)


def attack_agents(url: str, stop, out) -> None:
    def run(i, stop, out):
        rng = random.Random(i)
        with httpx.Client(base_url=url, timeout=120) as c:
            while not stop.is_set():
                body = {"env": "gaussian", "level": LEVEL + rng.randrange(100), "agent": "spatial"}
                try:
                    r = c.post("/api/episodes", json=body, headers={"X-Forwarded-For": random_ip(rng)})
                    out.put(r.status_code)
                    if r.status_code == 503:
                        time.sleep(0.05)  # a flood ignores Retry-After, but do not spin on one core
                except httpx.HTTPError as err:
                    out.put(type(err).__name__)
    _threads(8, run, stop, out)


def attack_cheap(url: str, stop, out) -> None:
    """The agent flood's request rate with requests that cost nothing but their handling (422): a control."""
    def run(i, stop, out):
        rng = random.Random(i)
        with httpx.Client(base_url=url, timeout=120) as c:
            while not stop.is_set():
                body = {"env": "gaussian", "level": LEVEL, "agent": "no-such-agent"}
                try:
                    r = c.post("/api/episodes", json=body, headers={"X-Forwarded-For": random_ip(rng)})
                    out.put(r.status_code)
                    time.sleep(0.05)
                except httpx.HTTPError as err:
                    out.put(type(err).__name__)
    _threads(8, run, stop, out)


def attack_grid32(url: str, stop, out) -> None:
    def run(i, stop, out):
        with httpx.Client(base_url=url, timeout=120) as c:
            k = 0
            while not stop.is_set() and k < 80:
                k += 1
                try:
                    r = c.post("/api/episodes", json={"env": "terrain", "level": LEVEL + 1000 * i + k, "grid": 32},
                               headers=ADMIN)
                    out.put(r.status_code)
                except httpx.HTTPError as err:
                    out.put(type(err).__name__)
    _threads(2, run, stop, out)


def attack_bomb(url: str, stop, out, bomb_path: str) -> None:
    bomb = Path(bomb_path).read_bytes()
    big = b"\0" * (16 * 1024 * 1024 - 4096)

    def run(i, stop, out):
        with httpx.Client(base_url=url, timeout=120) as c:
            while not stop.is_set():
                try:
                    if i == 0:
                        r = c.post("/api/policies", headers=ADMIN, files={"file": ("bomb.pt", bomb)})
                    else:
                        r = c.post("/api/policies", files={"file": ("big.pt", big)})
                    out.put(r.status_code)
                except httpx.HTTPError as err:
                    out.put(type(err).__name__)
    _threads(2, run, stop, out)


def attack_evals(url: str, stop, out) -> None:
    rng = random.Random(5)
    job = {"env": "gaussian", "agent": "spatial", "episodes": 100, "runs": 5}
    with httpx.Client(base_url=url, timeout=30) as c:
        while not stop.is_set():
            try:
                out.put(c.post("/api/evaluations", json=job, headers={"X-Forwarded-For": random_ip(rng)}).status_code)
            except httpx.HTTPError as err:
                out.put(type(err).__name__)


def attack_idle(url: str, stop, out, n: int) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, max(soft, n + 256)), hard))
    host, port = url.split("//")[1].split(":")
    socks: list[socket.socket] = []

    def fill():
        while len(socks) < n and not stop.is_set():
            try:
                s = socket.create_connection((host, int(port)), timeout=2)
                s.setblocking(False)
                if len(socks) % 2:
                    s.send(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")
                socks.append(s)
                out.put("opened")
            except OSError as err:
                out.put(f"connect {type(err).__name__}")
                time.sleep(0.05)

    fill()
    while not stop.is_set():
        alive = []
        for s in socks:
            try:
                s.send(b"X")  # slowloris trickle
                alive.append(s)
            except (BlockingIOError, InterruptedError):
                alive.append(s)
            except OSError:
                s.close()
                out.put("closed by server")
        socks[:] = alive
        fill()
        time.sleep(0.5)
    for s in socks:
        s.close()


ATTACKS = {"404-churn": attack_churn, "idle-conns": attack_idle, "agent-flood": attack_agents, "cheap-flood": attack_cheap,
           "grid32-flood": attack_grid32, "zip-bomb": attack_bomb, "eval-flood": attack_evals}


# ---- the players ---------------------------------------------------------------------------------
class RawConnection(_RawConnection):
    """serve_load's keep-alive socket client, with this player's own client address (X-Forwarded-For)."""

    def __init__(self, host: str, port: int, ip: str):
        super().__init__(host, port)
        self.ip = ip

    def extra_headers(self) -> str:
        return f"X-Forwarded-For: {self.ip}\r\n"


async def players(url: str, n: int, seconds: float, think_s: float) -> tuple[list[float], Counter]:
    host, port = url.split("//")[1].split(":")
    lat: list[float] = []
    errors: Counter = Counter()
    deadline = time.monotonic() + seconds

    async def one(i: int) -> None:
        conn = RawConnection(host, int(port), f"10.255.0.{i + 1}")
        rng = random.Random(i)
        episode, seq = None, 0
        while time.monotonic() < deadline:
            if episode is None:
                try:
                    status, body = await conn.request("POST", "/api/episodes", {"env": "gaussian", "level": LEVEL + i})
                except ConnectionError:
                    errors["connection lost"] += 1
                    continue
                if status != 201:
                    errors[f"create {status}"] += 1
                    await asyncio.sleep(1)
                    continue
                episode, seq = body["id"], 0
            await asyncio.sleep(rng.uniform(0.5, 1.5) * think_s)
            seq += 1
            step = {"seq": seq, "action": rng.choice(MOVES)}
            t = time.perf_counter()
            for _attempt in range(5):  # a lost answer is re-sent as is: seq makes that idempotent
                try:
                    status, body = await conn.request("POST", f"/api/episodes/{episode}/steps", step)
                    break
                except ConnectionError:
                    errors["connection lost"] += 1
                    await asyncio.sleep(0.05)
            else:
                episode = None
                continue
            lat.append(time.perf_counter() - t)
            if status != 200:
                errors[f"step {status}"] += 1
            if status == 409 or (status == 200 and (body.get("truncated") or body.get("terminated"))):
                episode = None
        await conn.close()

    await asyncio.gather(*(one(i) for i in range(n)))
    return lat, errors


def _is_tracker(pid: int) -> bool:
    try:
        return b"resource_tracker" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return True


class RssSampler(threading.Thread):
    """Peak RSS of the busiest worker process, and of the agent processes of all workers together."""

    def __init__(self, pid: int, workers: int):
        super().__init__(daemon=True)
        self.pid = pid
        self.workers = workers
        self.peak = 0
        self.peak_children = 0
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                if self.workers == 1:
                    workers = [self.pid]
                else:
                    workers = [c for c in child_pids(self.pid) if not _is_tracker(c)]
                self.peak = max([self.peak] + [rss_bytes(w) for w in workers])
                agents = [c for w in workers for c in child_pids(w) if not _is_tracker(c)]
                self.peak_children = max(self.peak_children, sum(rss_bytes(c) for c in agents))
            except OSError:
                pass
            time.sleep(0.1)


def _attacker(nice: int, fn, *args) -> None:
    if nice:
        os.nice(nice)
    fn(*args)


def run_phase(name: str, server: ServerProcess, args, extra) -> dict:
    ctx = multiprocessing.get_context("spawn")
    stop, out = ctx.Event(), ctx.Queue()
    proc = None
    if name in ATTACKS:
        fn = ATTACKS[name]
        proc_args = (args.attacker_nice, fn, server.url, stop, out) + tuple(extra.get(name, ()))
        proc = ctx.Process(target=_attacker, args=proc_args, daemon=True)
        proc.start()
        time.sleep(1.0)  # let the attack get going before measuring
    sampler = RssSampler(server.pid, args.workers)
    sampler.start()
    lat, errors = asyncio.run(players(server.url, args.players, args.seconds, args.think_ms / 1000))
    sampler.stop.set()
    sampler.join()
    answers = stop_attacker(proc, stop, out, join_s=30)
    health = time.perf_counter()
    httpx.get(server.url + "/api/health", timeout=30)
    return {"phase": name, "steps": len(lat), "p50_ms": 1e3 * pct(lat, 50), "p95_ms": 1e3 * pct(lat, 95),
            "p99_ms": 1e3 * pct(lat, 99), "max_ms": 1e3 * max(lat, default=float("nan")),
            "player_errors": dict(errors), "attack_answers": dict(answers),
            "worker_rss_peak_mb": sampler.peak / 2**20, "agent_processes_rss_peak_mb": sampler.peak_children / 2**20,
            "health_after_ms": 1e3 * (time.perf_counter() - health)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=8.0, help="measured seconds per phase")
    parser.add_argument("--players", type=int, default=10)
    parser.add_argument("--think-ms", type=float, default=100.0, help="mean pause between a player's steps")
    parser.add_argument("--idle", type=int, default=2000, help="idle/slowloris connections in the idle-conns phase")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--attacker-nice", type=int, default=0,
                        help="run the attack processes this much nicer than the server (0: same priority; on a "
                             "small shared machine the attackers' own CPU otherwise competes with the server)")
    parser.add_argument("--phases", default=",".join(PHASES), help=f"comma-separated, from {','.join(PHASES)}")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    phases = [p for p in args.phases.split(",") if p]
    unknown = set(phases) - set(PHASES)
    if unknown:
        parser.error(f"unknown phases: {', '.join(sorted(unknown))}")
    if "baseline" not in phases:
        phases.insert(0, "baseline")

    tmp = Path(tempfile.mkdtemp(prefix="vsearch-abuse-"))
    extra: dict[str, tuple] = {"idle-conns": (args.idle,)}
    if "zip-bomb" in phases:
        bomb = tmp / "bomb.pt"
        bomb.write_bytes(bomb_checkpoint(2 * 1024**3))
        extra["zip-bomb"] = (str(bomb),)
        print(f"zip bomb: {bomb.stat().st_size / 2**20:.1f} MB file, 2048 MB tensor", file=sys.stderr)
    server = ServerProcess(f"sqlite:///{tmp / 'abuse.db'}", admin_token=ADMIN_TOKEN, log_path=tmp / "server.log",
                           workers=args.workers)
    rows = []
    with server:
        # warm up: the shipped spatial policy and the agent pool, so the first phase does not pay for them
        httpx.post(server.url + "/api/episodes", json={"env": "gaussian", "level": LEVEL, "agent": "spatial"},
                   headers=ADMIN, timeout=300)
        for name in phases:
            if name == "eval-flood":  # a spatial evaluation really runs through this phase
                r = httpx.post(server.url + "/api/evaluations", headers=ADMIN, timeout=30,
                               json={"env": "gaussian", "agent": "spatial", "episodes": 100, "runs": 5})
                assert r.status_code == 202, r.text
            print(f"phase {name} ...", file=sys.stderr, flush=True)
            rows.append(run_phase(name, server, args, extra))
        log_text = server.log_path.read_text(errors="replace")
    shutil.rmtree(tmp, ignore_errors=True)
    base = rows[0]
    if args.json:
        print(json.dumps({"rows": rows, "log_lines": log_text.count("\n"), "tracebacks": log_text.count("Traceback")},
                         indent=2))
        return 0
    print(f"\n{args.players} players, think {args.think_ms:.0f} ms, {args.seconds:.0f} s per phase, "
          f"{args.workers} worker(s), attackers at nice +{args.attacker_nice}; p95 vs the baseline of this run")
    print(f"{'phase':<14}{'steps':>7}{'p50 ms':>9}{'p95 ms':>9}{'p99 ms':>9}{'x base':>8}{'RSS MB':>9}{'agents MB':>11}  "
          "attack answers / player errors")
    for r in rows:
        ratio = r["p95_ms"] / base["p95_ms"] if base["p95_ms"] else float("nan")
        answers = ", ".join(f"{k}: {v}" for k, v in sorted(r["attack_answers"].items())) or "-"
        errors = ", ".join(f"{k}: {v}" for k, v in sorted(r["player_errors"].items()))
        print(f"{r['phase']:<14}{r['steps']:>7}{r['p50_ms']:>9.1f}{r['p95_ms']:>9.1f}{r['p99_ms']:>9.1f}{ratio:>8.2f}"
              f"{r['worker_rss_peak_mb']:>9.0f}{r['agent_processes_rss_peak_mb']:>11.0f}  {answers}"
              + (f" | players: {errors}" if errors else ""))
    print(f"server log: {log_text.count(chr(10))} lines, {log_text.count('Traceback')} tracebacks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
