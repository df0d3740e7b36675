"""Load test: 50 concurrent simulated players × 200 steps against a real `vsearch serve` process.

Each player starts an episode and steps it with its own seq, re-sending some steps as a
flaky client would. The script reports p50/p95/p99 step latency and steps/s, with
ratios against a floor measured in the same run under the same concurrency
(GET /api/health: an HTTP round trip through the app that does no work), the server's
CPU time per request, and then checks in the database that every step was stored
exactly once.

By default the players talk over plain asyncio sockets (HTTP/1.1 keep-alive, one
connection per player): httpx.AsyncClient (`--client httpx`) costs more CPU per request
than the server itself, and on a two-core machine the load generator would then take
the server's CPU. The server runs `--workers 2` by default; a player's connection stays
with one worker, so its live engine stays warm there.

    python benchmarks/serve_load.py [--players 50] [--steps 200] [--think-ms 200] [--workers 2] [--client raw|httpx] [--json]
    python benchmarks/serve_load.py --saturate                      # no think time: the server's ceiling
    python benchmarks/serve_load.py --players 150 --think-ms 200    # human pace
    python benchmarks/serve_load.py --saturate --backend postgres   # the same on a throwaway PostgreSQL

`--backend postgres` starts Debian's PostgreSQL (tests/postgres_server.py) with its own
durability defaults (fsync on), against SQLite in WAL mode with synchronous=NORMAL.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import multiprocessing
import os
import queue
import random
import statistics
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from server.testing import ServerProcess  # noqa: E402

MOVES = ("UP", "DOWN", "LEFT", "RIGHT")  # no INDICATE, so no episode ends before its last step


def pct(xs: list[float], q: float) -> float:
    """The q-th percentile (nearest rank) of `xs`; nan when empty. The benchmarks' one definition."""
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


def stop_attacker(proc: multiprocessing.Process | None, stop, out, join_s: float) -> Counter:
    """Tell an attacker process to stop (its `stop` event), give it `join_s` to finish, and count what
    it put on its `out` queue (one item per answer it got) while it ran. The abuse benchmarks' one ending.

    The queue is read while the process finishes: a process cannot exit before its queue's pipe is
    read, so joining first waited out `join_s` and then counted only what a full pipe held (64 KiB)."""
    stop.set()
    answers: Counter = Counter()
    if proc is None:
        return answers
    deadline = time.monotonic() + join_s
    while proc.is_alive() and time.monotonic() < deadline:
        with contextlib.suppress(queue.Empty):
            answers[str(out.get(timeout=0.1))] += 1
    if proc.is_alive():
        proc.terminate()
    while True:
        try:
            answers[str(out.get(timeout=0.2))] += 1
        except Exception:  # queue.Empty once it is drained (or a queue a killed process left broken)
            break
    return answers
TEST_LEVEL_START = 1_000_000_000
RETRIES = 5


def _stat(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process and its children (Linux /proc), robust to other load."""
    if _stat(pid) is None:
        return float("nan")
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (fields := _stat(int(entry.name))) is not None:
            children.setdefault(int(fields[1]), []).append(int(entry.name))
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        if (fields := _stat(p)) is not None:
            total += int(fields[11]) + int(fields[12])
        todo += children.get(p, [])
    return total / os.sysconf("SC_CLK_TCK")


class HttpxClient:
    """One shared httpx.AsyncClient connection pool for every player."""

    def __init__(self, url: str, players: int):
        limits = httpx.Limits(max_connections=players + 8, max_keepalive_connections=players + 8)
        self.http = httpx.AsyncClient(base_url=url, timeout=60, limits=limits)

    def player(self) -> HttpxClient:
        return self

    async def request(self, method: str, path: str, body: dict | None = None) -> tuple[int, dict]:
        r = await self.http.request(method, path, json=body)
        return r.status_code, r.json()

    async def close(self) -> None:
        await self.http.aclose()


class RawConnection:
    """A minimal HTTP/1.1 keep-alive client on asyncio streams: one connection, one request at a time."""

    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def request(self, method: str, path: str, body: dict | None = None) -> tuple[int, dict]:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        payload = b"" if body is None else json.dumps(body).encode()
        head = f"{method} {path} HTTP/1.1\r\nHost: {self.host}\r\n{self.extra_headers()}Content-Length: {len(payload)}\r\n"
        if body is not None:
            head += "Content-Type: application/json\r\n"
        try:
            self.writer.write(head.encode() + b"\r\n" + payload)
            status_line = await self.reader.readline()
            if not status_line:
                raise ConnectionError("the server closed the connection")
            length = 0
            while (line := await self.reader.readline()) not in (b"\r\n", b""):
                name, _, value = line.decode("latin-1").partition(":")
                if name.lower() == "content-length":
                    length = int(value)
            data = await self.reader.readexactly(length)
        except (OSError, asyncio.IncompleteReadError, ConnectionError):
            await self.close()
            raise ConnectionError(f"{method} {path}: connection lost") from None
        try:
            return int(status_line.split()[1]), json.loads(data)
        except ValueError:  # uvicorn's own 503 (concurrency limit) is plain text
            return int(status_line.split()[1]), {"detail": data.decode("latin-1")}

    def extra_headers(self) -> str:
        """Header lines (each ending in CRLF) that a subclass adds to every request."""
        return ""

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


class RawClient:
    def __init__(self, url: str, players: int):
        parts = urlsplit(url)
        self.host, self.port = parts.hostname, parts.port
        self.connections: list[RawConnection] = []

    def player(self) -> RawConnection:
        conn = RawConnection(self.host, self.port)
        self.connections.append(conn)
        return conn

    async def close(self) -> None:
        for conn in self.connections:
            await conn.close()


async def call(conn, method: str, path: str, body: dict | None, dropped: list[str]) -> tuple[int, dict]:
    """One request, re-sent as is when the connection drops (what seq idempotency is for)."""
    for attempt in range(RETRIES):
        try:
            return await conn.request(method, path, body)
        except (httpx.TransportError, ConnectionError) as err:
            dropped.append(f"{path}: {type(err).__name__}")
            await asyncio.sleep(0.05 * (attempt + 1))
    return await conn.request(method, path, body)


@dataclass
class Timings:
    name: str
    seconds: list[float]
    wall: float
    server_cpu: float = float("nan")  # CPU seconds of the server process attributed to these requests
    context: dict | None = None

    def pct(self, q: float) -> float:
        return pct(self.seconds, q)

    def row(self) -> dict:
        return {
            "name": self.name, "requests": len(self.seconds), "p50_ms": 1e3 * self.pct(50), "p95_ms": 1e3 * self.pct(95),
            "p99_ms": 1e3 * self.pct(99), "mean_ms": 1e3 * statistics.fmean(self.seconds), "per_s": len(self.seconds) / self.wall,
            "server_cpu_ms_per_request": 1e3 * self.server_cpu / len(self.seconds),
        }


async def settle(pid: int, quiet_cpu_s: float = 0.05, limit_s: float = 180.0) -> float:
    """Wait until the server's process tree uses under `quiet_cpu_s` of CPU in a second: `vsearch serve`
    starts its agent processes in the background, and a floor measured while they import torch
    would be slow and ease every ratio against it. Returns the seconds waited."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < limit_s:
        c0 = cpu_seconds(pid)
        await asyncio.sleep(1.0)
        if cpu_seconds(pid) - c0 < quiet_cpu_s:
            break
    return time.perf_counter() - t0


async def measured_floor(client, pid: int, args: argparse.Namespace, dropped: list[str]) -> Timings:
    cpu0 = cpu_seconds(pid)
    floor = await health_floor(client, args.players, max(10, args.steps // 4), args.think_ms / 1e3, dropped)
    floor.server_cpu = cpu_seconds(pid) - cpu0
    return floor


async def health_floor(client, players: int, per_player: int, think_s: float, dropped: list[str]) -> Timings:
    """GET /api/health by the same players at the same pace: the round trip a step costs on top of."""
    lat: list[float] = []

    async def one(conn, rng):
        for _ in range(per_player):
            if think_s > 0:
                await asyncio.sleep(rng.uniform(0.5, 1.5) * think_s)
            t = time.perf_counter()
            status, _ = await call(conn, "GET", "/api/health", None, dropped)
            lat.append(time.perf_counter() - t)
            assert status == 200

    conns = [client.player() for _ in range(players)]
    t0 = time.perf_counter()
    await asyncio.gather(*(one(c, random.Random(-i)) for i, c in enumerate(conns)))
    return Timings("GET /api/health (floor)", lat, time.perf_counter() - t0)


async def play(conn, i: int, steps: int, retry_rate: float, think_s: float, step_lat: list[float],
               retry_lat: list[float], problems: list[str], dropped: list[str]) -> str:
    status, episode = await call(conn, "POST", "/api/episodes", {"env": "gaussian", "level": TEST_LEVEL_START + i}, dropped)
    assert status == 201, episode
    eid = episode["id"]
    rng = random.Random(i)
    for seq in range(1, steps + 1):
        if think_s > 0:  # a person looks at the view before the next key press
            await asyncio.sleep(rng.uniform(0.5, 1.5) * think_s)
        body = {"seq": seq, "action": rng.choice(MOVES), "client_ts": time.time()}
        t = time.perf_counter()
        status, first = await call(conn, "POST", f"/api/episodes/{eid}/steps", body, dropped)
        step_lat.append(time.perf_counter() - t)
        if status != 200:
            problems.append(f"{eid} seq {seq}: HTTP {status} {first}")
            return eid
        if rng.random() < retry_rate:  # the answer was "lost": send the same step again
            t = time.perf_counter()
            status, again = await call(conn, "POST", f"/api/episodes/{eid}/steps", body, dropped)
            retry_lat.append(time.perf_counter() - t)
            if status != 200 or again != first:
                problems.append(f"{eid} seq {seq}: the retry answered {status} {again}, not {first}")
    return eid


async def run(url: str, pid: int, args: argparse.Namespace):
    client = (RawClient if args.client == "raw" else HttpxClient)(url, args.players)
    dropped: list[str] = []
    try:
        await call(client.player(), "GET", "/api/health", None, dropped)
        settled_s = await settle(pid)
        floors = [await measured_floor(client, pid, args, dropped)]
        step_lat: list[float] = []
        retry_lat: list[float] = []
        problems: list[str] = []
        conns = [client.player() for _ in range(args.players)]
        t0, cpu0, client0 = time.perf_counter(), cpu_seconds(pid), time.process_time()
        ids = await asyncio.gather(*(play(conns[i], i, args.steps, args.retry_rate, args.think_ms / 1e3, step_lat,
                                          retry_lat, problems, dropped) for i in range(args.players)))
        wall, cpu, client_cpu = time.perf_counter() - t0, cpu_seconds(pid) - cpu0, time.process_time() - client0
        floors.append(await measured_floor(client, pid, args, dropped))
    finally:
        await client.close()
    n = len(step_lat) + len(retry_lat)  # the play phase's server CPU also covers episode creation and retries
    # the floor is the faster of the two, so that a floor measured while something else ran never eases the bar
    floor = max(floors, key=lambda f: len(f.seconds) / f.wall)
    floor.context = {"floor_per_s_before_after": [len(f.seconds) / f.wall for f in floors], "settled_s": settled_s}
    out = [floor, Timings("POST .../steps (new step)", step_lat, wall, cpu * len(step_lat) / n)]
    if retry_lat:
        out.append(Timings("POST .../steps (retried seq)", retry_lat, wall, cpu * len(retry_lat) / n))
    return out, list(ids), problems, dropped, 1e3 * client_cpu / n


def verify(db_url: str, episode_ids: list[str], steps: int) -> dict:
    """Count the stored steps straight from the database (SQLite file or PostgreSQL)."""
    from sqlalchemy import bindparam, create_engine, text

    engine = create_engine(db_url)
    ids = {"ids": episode_ids, "n": steps}
    expand = [bindparam("ids", expanding=True)]
    try:
        with engine.connect() as con:
            def one(sql: str) -> int:
                return con.execute(text(sql).bindparams(*expand), ids).scalar_one()

            total = one("SELECT COUNT(*) FROM steps WHERE episode_id IN :ids")
            dupes = one("SELECT COUNT(*) FROM (SELECT episode_id, seq FROM steps WHERE episode_id IN :ids "
                        "GROUP BY episode_id, seq HAVING COUNT(*) > 1) AS d")
            complete = one("SELECT COUNT(*) FROM (SELECT episode_id FROM steps WHERE episode_id IN :ids "
                           "GROUP BY episode_id HAVING COUNT(*) = :n AND MIN(seq) = 1 AND MAX(seq) = :n) AS c")
            rows_ok = one("SELECT COUNT(*) FROM episodes WHERE id IN :ids AND step = :n")
    finally:
        engine.dispose()
    expected = len(episode_ids) * steps
    return {"expected": expected, "stored": total, "duplicates": dupes, "complete_episodes": complete,
            "episode_rows_at_final_step": rows_ok,
            "ok": total == expected and dupes == 0 and complete == rows_ok == len(episode_ids)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--players", type=int, default=50, help="concurrent simulated players")
    ap.add_argument("--steps", type=int, default=200, help="steps per player")
    ap.add_argument("--think-ms", type=float, default=200.0,
                    help="mean pause before each key press (uniform 0.5-1.5x); 0 hammers the server as fast as it answers")
    ap.add_argument("--retry-rate", type=float, default=0.05, help="fraction of steps re-sent with the same seq")
    ap.add_argument("--client", choices=["httpx", "raw"], default="raw",
                    help="how the players talk HTTP: raw asyncio sockets (cheap), or httpx.AsyncClient (about 4 ms of "
                         "CPU per request here, more than the server spends, on the same two cores)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="server worker processes (vsearch serve --workers; default: up to 2, the cores here)")
    ap.add_argument("--saturate", action="store_true", help="no think time (same as --think-ms 0): the server's ceiling")
    ap.add_argument("--backend", choices=["sqlite", "postgres"], default="sqlite",
                    help="the server's database: a SQLite file (WAL), or a throwaway PostgreSQL server")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args()
    if args.saturate:
        args.think_ms = 0.0

    tmp = Path(tempfile.mkdtemp(prefix="vsearch-load-"))
    with contextlib.ExitStack() as stack:
        if args.backend == "postgres":
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
            from postgres_server import new_database, postgres_server, why_not

            if (reason := why_not()) is not None:
                print(f"PostgreSQL cannot start here: {reason}", file=sys.stderr)
                return 2
            db_url = new_database(stack.enter_context(postgres_server(durable=True)))
        else:
            db_url = f"sqlite:///{tmp / 'load.db'}"
        # every simulated player connects from 127.0.0.1: lift the per-client quotas (tested in test_hardening)
        quotas = {"VSEARCH_REQUESTS_PER_SECOND": "1000000", "VSEARCH_EPISODES_PER_MINUTE": "1000000"}
        with ServerProcess(db_url, log_path=tmp / "server.log", workers=args.workers, extra_env=quotas) as server:
            timings, ids, problems, dropped, client_ms = asyncio.run(run(server.url, server.proc.pid, args))
        check = verify(db_url, ids, args.steps)
    rows = [t.row() for t in timings]
    floor, step = rows[0], rows[1]
    for r in rows:
        r["p50_x_floor"] = r["p50_ms"] / floor["p50_ms"]
        r["p95_x_floor"] = r["p95_ms"] / floor["p95_ms"]
        r["cpu_x_floor"] = r["server_cpu_ms_per_request"] / floor["server_cpu_ms_per_request"]
    result = {"players": args.players, "steps_per_player": args.steps, "think_ms": args.think_ms, "client": args.client,
              "workers": args.workers, "backend": args.backend, "steps_per_s_x_health": step["per_s"] / floor["per_s"],
              "baseline": floor["name"], "rows": rows, "steps_per_s": step["per_s"], "step_p50_ms": step["p50_ms"],
              "step_p95_ms": step["p95_ms"], "bar_p95_ms": 50.0, "storage": check, "problems": problems[:20],
              "resent_after_dropped_connection": len(dropped), "client_cpu_ms_per_step": client_ms,
              **timings[0].context, "cpus": os.cpu_count(), "load_average": os.getloadavg(), "ok": check["ok"] and not problems}
    if args.json:
        print(json.dumps(result))
        return 0 if result["ok"] else 1
    print(f"{args.players} players × {args.steps} steps, think time {args.think_ms:.0f} ms, {args.client} clients, "
          f"against vsearch serve --workers {args.workers} ({'SQLite WAL' if args.backend == 'sqlite' else 'PostgreSQL'}) "
          f"on {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}")
    before, after = timings[0].context["floor_per_s_before_after"]
    print(f"baseline: {floor['name']}, the same players at the same pace, measured before and after the steps "
          f"({before:.0f} and {after:.0f} req/s; the faster is the floor), once the server was idle "
          f"({timings[0].context['settled_s']:.0f} s after its start)")
    print(f"{'request':<30}{'n':>7}{'p50 ms':>9}{'p95 ms':>9}{'p99 ms':>9}{'req/s':>9}{'p50 ×':>8}{'p95 ×':>8}"
          f"{'cpu ms':>8}{'cpu ×':>7}")
    for r in rows:
        print(f"{r['name']:<30}{r['requests']:>7}{r['p50_ms']:>9.2f}{r['p95_ms']:>9.2f}{r['p99_ms']:>9.2f}"
              f"{r['per_s']:>9.0f}{r['p50_x_floor']:>8.2f}{r['p95_x_floor']:>8.2f}"
              f"{r['server_cpu_ms_per_request']:>8.2f}{r['cpu_x_floor']:>7.2f}")
    print("cpu ms: the server process's CPU time per request (user + system), which other load does not inflate;")
    print(f"the simulated players themselves used {client_ms:.2f} ms of CPU per step on the same machine")
    print(f"steps/s {step['per_s']:.0f} = {result['steps_per_s_x_health']:.2f} x the health floor's requests/s · "
          f"step p95 {step['p95_ms']:.1f} ms = {step['p95_x_floor']:.2f} x its p95")
    print(f"stored {check['stored']}/{check['expected']} steps, {check['duplicates']} duplicated, "
          f"{check['complete_episodes']}/{len(ids)} episodes complete: {'OK' if result['ok'] else 'FAILED'}")
    if dropped:
        print(f"{len(dropped)} requests re-sent after a dropped connection (e.g. {dropped[0]})")
    for p in problems[:5]:
        print("problem:", p)
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
