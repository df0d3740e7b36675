"""Load test: 50 concurrent simulated players × 200 steps against a real `vsearch serve` process.

Each player starts an episode and steps it with its own seq, re-sending some steps as a
flaky client would. The script reports p50/p95/p99 step latency and steps/s, with
ratios against a floor measured in the same run under the same concurrency
(GET /api/health: the cost of an HTTP round trip through the app with no work), then
checks in the database that every step was stored exactly once.

    python benchmarks/serve_load.py [--players 50] [--steps 200] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import sqlite3
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from server.testing import ServerProcess  # noqa: E402

MOVES = ("UP", "DOWN", "LEFT", "RIGHT")  # no INDICATE, so no episode ends before its last step
TEST_LEVEL_START = 1_000_000_000


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (Linux /proc), robust to other load on the machine."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass
class Timings:
    name: str
    seconds: list[float]
    wall: float
    server_cpu: float = float("nan")  # CPU seconds the server process used during this phase

    def pct(self, q: float) -> float:
        xs = sorted(self.seconds)
        return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]

    def row(self) -> dict:
        return {
            "name": self.name, "requests": len(self.seconds), "p50_ms": 1e3 * self.pct(50), "p95_ms": 1e3 * self.pct(95),
            "p99_ms": 1e3 * self.pct(99), "mean_ms": 1e3 * statistics.fmean(self.seconds), "per_s": len(self.seconds) / self.wall,
            "server_cpu_ms_per_request": 1e3 * self.server_cpu / len(self.seconds),
        }


async def health_floor(http: httpx.AsyncClient, players: int, per_player: int) -> Timings:
    lat: list[float] = []

    async def one():
        for _ in range(per_player):
            t = time.perf_counter()
            r = await http.get("/api/health")
            lat.append(time.perf_counter() - t)
            r.raise_for_status()

    t0 = time.perf_counter()
    await asyncio.gather(*(one() for _ in range(players)))
    return Timings("GET /api/health (floor)", lat, time.perf_counter() - t0)


async def post(http: httpx.AsyncClient, url: str, body: dict, transport_retries: list[str]) -> httpx.Response:
    """POST, re-sending the same body when the connection drops (what seq idempotency is for)."""
    for attempt in range(5):
        try:
            return await http.post(url, json=body)
        except httpx.TransportError as err:
            transport_retries.append(f"{url}: {type(err).__name__}")
            await asyncio.sleep(0.05 * (attempt + 1))
    return await http.post(url, json=body)


async def play(http: httpx.AsyncClient, i: int, steps: int, retry_rate: float, think_s: float, step_lat: list[float],
               retry_lat: list[float], mismatches: list[str], transport_retries: list[str]) -> str:
    r = await post(http, "/api/episodes", {"env": "gaussian", "level": TEST_LEVEL_START + i}, transport_retries)
    r.raise_for_status()
    eid = r.json()["id"]
    rng = random.Random(i)
    for seq in range(1, steps + 1):
        if think_s > 0:  # a person looks at the view before the next key press
            await asyncio.sleep(rng.uniform(0.5, 1.5) * think_s)
        body = {"seq": seq, "action": rng.choice(MOVES), "client_ts": time.time()}
        t = time.perf_counter()
        r = await post(http, f"/api/episodes/{eid}/steps", body, transport_retries)
        step_lat.append(time.perf_counter() - t)
        if r.status_code != 200:
            mismatches.append(f"{eid} seq {seq}: HTTP {r.status_code} {r.text[:200]}")
            return eid
        first = r.json()
        if rng.random() < retry_rate:  # the answer was "lost": send the same step again
            t = time.perf_counter()
            again = await post(http, f"/api/episodes/{eid}/steps", body, transport_retries)
            retry_lat.append(time.perf_counter() - t)
            if again.status_code != 200 or again.json() != first:
                mismatches.append(f"{eid} seq {seq}: retry answered {again.status_code} {again.text[:200]}")
    return eid


def verify(db_path: Path, episode_ids: list[str], steps: int) -> dict:
    """Count the stored steps straight from the database file."""
    con = sqlite3.connect(db_path)
    try:
        marks = ",".join("?" * len(episode_ids))
        total = con.execute(f"SELECT COUNT(*) FROM steps WHERE episode_id IN ({marks})", episode_ids).fetchone()[0]
        dupes = con.execute(
            f"SELECT COUNT(*) FROM (SELECT episode_id, seq FROM steps WHERE episode_id IN ({marks}) "
            "GROUP BY episode_id, seq HAVING COUNT(*) > 1)", episode_ids).fetchone()[0]
        complete = con.execute(
            f"SELECT COUNT(*) FROM (SELECT episode_id FROM steps WHERE episode_id IN ({marks}) GROUP BY episode_id "
            "HAVING COUNT(*) = ? AND MIN(seq) = 1 AND MAX(seq) = ?)", [*episode_ids, steps, steps]).fetchone()[0]
        rows_ok = con.execute(f"SELECT COUNT(*) FROM episodes WHERE id IN ({marks}) AND step = ?",
                              [*episode_ids, steps]).fetchone()[0]
    finally:
        con.close()
    expected = len(episode_ids) * steps
    return {"expected": expected, "stored": total, "duplicates": dupes, "complete_episodes": complete,
            "episode_rows_at_final_step": rows_ok, "ok": total == expected and dupes == 0 and complete == len(episode_ids)
            and rows_ok == len(episode_ids)}


async def run(url: str, pid: int, players: int, steps: int, retry_rate: float, think_s: float):
    limits = httpx.Limits(max_connections=players + 8, max_keepalive_connections=players + 8)
    async with httpx.AsyncClient(base_url=url, timeout=60, limits=limits) as http:
        await http.get("/api/health")
        cpu0 = cpu_seconds(pid)
        floor = await health_floor(http, players, max(10, steps // 10))
        floor.server_cpu = cpu_seconds(pid) - cpu0
        step_lat: list[float] = []
        retry_lat: list[float] = []
        problems: list[str] = []
        transport: list[str] = []
        t0 = time.perf_counter()
        cpu0 = cpu_seconds(pid)
        client0 = time.process_time()
        ids = await asyncio.gather(*(play(http, i, steps, retry_rate, think_s, step_lat, retry_lat, problems, transport) for i in range(players)))
        wall = time.perf_counter() - t0
        cpu = cpu_seconds(pid) - cpu0
        client_cpu = time.process_time() - client0
    # the server CPU of the play phase covers the episode creations and the retries too
    out = [floor, Timings("POST .../steps (new step)", step_lat, wall, cpu * len(step_lat) / (len(step_lat) + len(retry_lat)))]
    if retry_lat:
        out.append(Timings("POST .../steps (retried seq)", retry_lat, wall))
    client_ms = 1e3 * client_cpu / (len(step_lat) + len(retry_lat))
    return out, list(ids), problems, transport, client_ms


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--players", type=int, default=50, help="concurrent simulated players")
    ap.add_argument("--steps", type=int, default=200, help="steps per player")
    ap.add_argument("--retry-rate", type=float, default=0.05, help="fraction of steps re-sent with the same seq")
    ap.add_argument("--think-ms", type=float, default=200.0,
                    help="mean pause before each key press (uniform 0.5-1.5x); 0 hammers the server as fast as it answers")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="vsearch-load-"))
    db_path = tmp / "load.db"
    with ServerProcess(f"sqlite:///{db_path}", log_path=tmp / "server.log") as server:
        timings, ids, problems, transport, client_ms = asyncio.run(run(server.url, server.proc.pid, args.players, args.steps, args.retry_rate,
                                                         args.think_ms / 1e3))
    check = verify(db_path, ids, args.steps)
    rows = [t.row() for t in timings]
    floor = rows[0]
    for r in rows:
        r["p50_x_floor"] = r["p50_ms"] / floor["p50_ms"]
        r["p95_x_floor"] = r["p95_ms"] / floor["p95_ms"]
        r["cpu_x_floor"] = r["server_cpu_ms_per_request"] / floor["server_cpu_ms_per_request"]
    step = rows[1]
    result = {"players": args.players, "steps_per_player": args.steps, "think_ms": args.think_ms, "baseline": floor["name"], "rows": rows,
              "steps_per_s": step["per_s"], "step_p50_ms": step["p50_ms"], "step_p95_ms": step["p95_ms"],
              "storage": check, "problems": problems[:20], "transport_retries": len(transport),
              "client_cpu_ms_per_step": client_ms, "bar_p95_ms": 50.0,
              "ok": check["ok"] and not problems}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{args.players} players × {args.steps} steps, think time {args.think_ms:.0f} ms, against a real server "
              f"(SQLite WAL); baseline: {floor['name']}, same concurrency, no think time")
        print(f"{'request':<30}{'n':>7}{'p50 ms':>9}{'p95 ms':>9}{'p99 ms':>9}{'req/s':>9}{'p50 ×':>8}{'p95 ×':>8}"
              f"{'cpu ms':>8}{'cpu ×':>7}")
        for r in rows:
            print(f"{r['name']:<30}{r['requests']:>7}{r['p50_ms']:>9.2f}{r['p95_ms']:>9.2f}{r['p99_ms']:>9.2f}"
                  f"{r['per_s']:>9.0f}{r['p50_x_floor']:>8.2f}{r['p95_x_floor']:>8.2f}"
                  f"{r['server_cpu_ms_per_request']:>8.2f}{r['cpu_x_floor']:>7.2f}")
        print("cpu ms: server process CPU time per request (user + system), which other load on the machine does not inflate;")
        print(f"the simulated players themselves used {client_ms:.2f} ms of CPU per step on the same machine")
        print(f"steps/s {step['per_s']:.0f} · step p95 {step['p95_ms']:.1f} ms (bar: < 50 ms)")
        print(f"stored {check['stored']}/{check['expected']} steps, {check['duplicates']} duplicated, "
              f"{check['complete_episodes']}/{len(ids)} episodes complete: {'OK' if result['ok'] else 'FAILED'}")
        if transport:
            print(f"{len(transport)} requests re-sent after a dropped connection (e.g. {transport[0]})")
        for p in problems[:5]:
            print("problem:", p)
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
