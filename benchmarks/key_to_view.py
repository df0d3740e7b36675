"""Key-to-view latency of the participant's page, with network latency injected at the client.

A participant presses a key and waits for the new view. The page sends one request per key
(POST /api/session/steps answers with the view inline), so at a round-trip time of R the
key-to-view time should be R plus the server's own time. This script measures it against a
real `vsearch serve`, with R injected by the client (half before sending, half after the
answer arrives), beside two baselines measured by the same players in the same run:

- GET /api/health: one round trip through the app that does no work (the floor);
- the two-request way, POST /api/episodes/{id}/steps then GET /api/episodes/{id}/view.png,
  which the page used before issue 12 (what one round trip per key saves).

    python benchmarks/key_to_view.py [--latency-ms 150] [--players 8] [--keys 60] [--think-ms 200] [--json]

The goal (issue 12): key-to-view at most one round trip plus 20 ms, i.e. p50 - floor p50 <= 20 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import urlsplit

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from serve_load import RawConnection, pct  # noqa: E402

from server.testing import ServerProcess  # noqa: E402

MOVES = ("UP", "DOWN", "LEFT", "RIGHT")  # moves only: no episode ends while we measure
TEST_LEVEL_START = 1_000_000_000


class Participant(RawConnection):
    """A raw keep-alive connection that carries a participant token and answers non-JSON bodies as bytes."""

    token = ""

    def extra_headers(self) -> str:
        return f"X-Participant-Token: {self.token}\r\n" if self.token else ""


class DelayedConnection:
    """Adds a round trip of `rtt_s` to every request: half on the way out, half on the way back."""

    def __init__(self, conn: RawConnection, rtt_s: float):
        self.conn, self.half = conn, rtt_s / 2

    async def request(self, method: str, path: str, body: dict | None = None):
        await asyncio.sleep(self.half)
        answer = await self.conn.request(method, path, body)
        await asyncio.sleep(self.half)
        return answer


async def raw_get_bytes(conn: RawConnection, path: str) -> tuple[int, bytes]:
    """GET a binary body (the view PNG) on the same keep-alive connection."""
    if conn.writer is None:
        conn.reader, conn.writer = await asyncio.open_connection(conn.host, conn.port)
    conn.writer.write(f"GET {path} HTTP/1.1\r\nHost: {conn.host}\r\n{conn.extra_headers()}\r\n".encode())
    status = int((await conn.reader.readline()).split()[1])
    length = 0
    while (line := await conn.reader.readline()) not in (b"\r\n", b""):
        name, _, value = line.decode("latin-1").partition(":")
        if name.lower() == "content-length":
            length = int(value)
    return status, await conn.reader.readexactly(length)


async def participant(url: str, i: int, args, out: dict[str, list[float]]) -> None:
    parts = urlsplit(url)
    raw = Participant(parts.hostname, parts.port)
    net = DelayedConnection(raw, args.latency_ms / 1e3)
    rng = random.Random(i)
    think = args.think_ms / 1e3
    status, joined = await raw.request("POST", "/api/studies/demo/participants", {"pid": f"latency-{i}"})
    assert status == 201, joined
    raw.token = joined["token"]
    for path in ("/api/session/consent", "/api/session/instructions", "/api/session/episode"):
        status, answer = await raw.request("POST", path, None)
        assert status == 200, (path, answer)
    seq = answer["step"]
    # the API episode for the two-request way, on its own connection
    api_raw = RawConnection(parts.hostname, parts.port)
    api = DelayedConnection(api_raw, args.latency_ms / 1e3)
    status, episode = await api_raw.request("POST", "/api/episodes", {"env": "gaussian", "level": TEST_LEVEL_START + i})
    assert status == 201, episode
    api_seq = 0
    for _ in range(args.keys):
        await asyncio.sleep(rng.uniform(0.5, 1.5) * think)
        kind = rng.randrange(3)
        t = time.perf_counter()
        if kind == 0:  # the page: one request, the view inline
            seq += 1
            status, answer = await net.request("POST", "/api/session/steps",
                                               {"seq": seq, "action": rng.choice(MOVES), "client_ts": time.time()})
            assert status == 200 and answer["view"].startswith("data:image/png;base64,"), answer
            base64.b64decode(answer["view"].split(",", 1)[1])
            out["key_to_view"].append(time.perf_counter() - t)
        elif kind == 1:  # the floor
            status, _ = await net.request("GET", "/api/health")
            assert status == 200
            out["health"].append(time.perf_counter() - t)
        else:  # the old way: the step, then its view
            api_seq += 1
            status, answer = await api.request("POST", f"/api/episodes/{episode['id']}/steps",
                                               {"seq": api_seq, "action": rng.choice(MOVES)})
            assert status == 200, answer
            await asyncio.sleep(args.latency_ms / 2e3)
            status, png = await raw_get_bytes(api_raw, f"/api/episodes/{episode['id']}/view.png?seq={api_seq}")
            await asyncio.sleep(args.latency_ms / 2e3)
            assert status == 200 and png[:4] == b"\x89PNG"
            out["two_requests"].append(time.perf_counter() - t)
    await raw.close()
    await api_raw.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--latency-ms", type=float, default=150.0, help="round-trip time injected at the client")
    ap.add_argument("--players", type=int, default=8, help="participants playing at once")
    ap.add_argument("--keys", type=int, default=60, help="requests per participant (a third of each kind)")
    ap.add_argument("--think-ms", type=float, default=200.0, help="mean pause before each key (uniform 0.5-1.5x)")
    ap.add_argument("--workers", type=int, default=1, help="server worker processes")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="vsearch-k2v-"))
    out: dict[str, list[float]] = {"health": [], "key_to_view": [], "two_requests": []}
    # one address plays every participant here: the per-address limits would measure themselves
    env = {"VSEARCH_JOINS_PER_CLIENT_PER_MINUTE": "1000", "VSEARCH_EPISODES_PER_MINUTE": "1000",
           "VSEARCH_REQUESTS_PER_SECOND": "100000"}
    with ServerProcess(f"sqlite:///{tmp / 'k2v.db'}", log_path=tmp / "server.log", workers=args.workers,
                       extra_env=env) as server:
        async def all_players():
            await asyncio.gather(*(participant(server.url, i, args, out) for i in range(args.players)))

        asyncio.run(all_players())
    floor = pct(out["health"], 50)
    rows = []
    for name, label in (("health", "GET /api/health (floor)"), ("key_to_view", "key → view, one request (the page)"),
                        ("two_requests", "key → view, step + GET view.png")):
        xs = out[name]
        rows.append({"name": label, "n": len(xs), "p50_ms": 1e3 * pct(xs, 50), "p95_ms": 1e3 * pct(xs, 95),
                     "mean_ms": 1e3 * statistics.fmean(xs), "p50_x_floor": pct(xs, 50) / floor,
                     "p50_over_floor_ms": 1e3 * (pct(xs, 50) - floor)})
    page = rows[1]
    result = {"latency_ms": args.latency_ms, "players": args.players, "think_ms": args.think_ms, "baseline": rows[0]["name"],
              "rows": rows, "goal_over_floor_ms": 20.0, "ok": page["p50_over_floor_ms"] <= 20.0,
              "cpus": os.cpu_count(), "load_average": os.getloadavg()}
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{args.players} participants, {args.latency_ms:.0f} ms round trip injected, think {args.think_ms:.0f} ms, "
          f"vsearch serve --workers {args.workers} on {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print(f"baseline: {rows[0]['name']}, the same participants in the same run")
    print(f"{'request':<38}{'n':>5}{'p50 ms':>9}{'p95 ms':>9}{'p50 ×':>8}{'p50 − floor':>13}")
    for r in rows:
        print(f"{r['name']:<38}{r['n']:>5}{r['p50_ms']:>9.1f}{r['p95_ms']:>9.1f}{r['p50_x_floor']:>8.2f}"
              f"{r['p50_over_floor_ms']:>11.1f} ms")
    print(f"goal: the page's key → view within one round trip + 20 ms of the floor: "
          f"{page['p50_over_floor_ms']:.1f} ms over, {'met' if result['ok'] else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
