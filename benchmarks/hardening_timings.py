"""How long the server's defences take, each against a baseline measured in the same run.

tests/test_hardening.py and tests/test_steps.py check what the defences answer; this script
times them, so that no test depends on the speed of the machine it runs on. A real
`vsearch serve` (1 worker, the hardening test's limits: --body-timeout 2, --header-timeout 1.5,
--limit-concurrency 48, --max-pending 20, an 8 MB checkpoint tensor limit) on a fresh SQLite
file, then per pair of rows (repeated `--repeats` times, the median kept):

- upload        a good (untrained, 3x3) checkpoint accepted (201): the baseline
  zip bomb      a 65 KB checkpoint expanding to a 64 MB tensor, refused (422) before loading
  big tensor    a stored 10 MB tensor over the limit, refused (422)
- health        GET /api/health on an open keep-alive connection: the baseline
  health, idle  the same while 60 idle and slowloris connections (more than --limit-concurrency) are open
- full body     POST /api/episodes whose body arrives at once: the baseline
  slow body     the same head with a body that never completes, answered 408; its "x" column is
                against --body-timeout, which the answer should follow closely
- lock free     Database.writing() taken with no other writer: the baseline
  lock held     taken while another Database (a second worker process's) holds it for `--hold` s;
                its "x" column is against the hold

    python benchmarks/hardening_timings.py [--repeats 3] [--hold 0.3] [--json]
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from server.testing import ServerProcess, bomb_checkpoint, rss_bytes  # noqa: E402

ADMIN_TOKEN = "timings-admin-token-of-24-chars-or-more"
ADMIN = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
HEADER_TIMEOUT = 1.5
BODY_TIMEOUT = 2.0
IDLE_CONNECTIONS = 60
LIMITS = {
    "VSEARCH_BODY_TIMEOUT": str(BODY_TIMEOUT),
    "VSEARCH_REQUESTS_PER_SECOND": "1000",
    "VSEARCH_EPISODES_PER_MINUTE": "1000",
    "VSEARCH_CHECKPOINT_TENSOR_LIMIT": str(8 * 1024 * 1024),
}


def timed(fn) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def tiny_checkpoint(tmp: Path) -> bytes:
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint

    path = save_checkpoint(tmp / "tiny.pt", make_agent("temporal", (3, 3)), env="gaussian",
                           train_levels=None, config={}, global_step=0)
    return path.read_bytes()


def uploads(http: httpx.Client, tmp: Path) -> dict[str, float]:
    good, bomb = tiny_checkpoint(tmp), bomb_checkpoint(64 * 1024 * 1024)
    big = bomb_checkpoint(10 * 1024 * 1024, compressed=False)
    out = {}
    for name, blob, status in (("upload", good, 201), ("zip bomb", bomb, 422), ("big tensor", big, 422)):
        seconds, r = timed(lambda blob=blob: http.post("/api/policies", headers=ADMIN, files={"file": ("x.pt", blob)}))
        assert r.status_code == status, (name, r.status_code, r.text)
        out[name] = seconds
    return out


def health(server: ServerProcess) -> dict[str, float]:
    with httpx.Client(base_url=server.url, timeout=30) as player:
        player.get("/api/health")  # the keep-alive connection is open before the attack
        calm, _ = timed(lambda: player.get("/api/health"))
        socks = []
        for i in range(IDLE_CONNECTIONS):
            s = socket.create_connection(("127.0.0.1", server.port), timeout=5)
            if i % 2:
                s.sendall(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")  # a request head that never ends
            socks.append(s)
        try:
            attacked, r = timed(lambda: player.get("/api/health"))
            assert r.status_code == 200, r.text
        finally:
            for s in socks:
                s.close()
    return {"health": calm, "health, idle": attacked}


def bodies(server: ServerProcess) -> dict[str, float]:
    head = (b"POST /api/episodes HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: %d\r\n\r\n")
    body = b'{"env": "gaussian", "level": 1000000000}'
    out = {}
    for name, sent, status in (("full body", head % len(body) + body, b"201"),
                               ("slow body", head % 100 + b'{"env"', b"408")):
        with socket.create_connection(("127.0.0.1", server.port), timeout=30) as s:
            s.sendall(sent)
            seconds, answer = timed(lambda s=s: s.recv(4096))
        assert answer.split(b" ")[1] == status, answer[:80]
        out[name] = seconds
    return out


def writer_lock(tmp: Path, hold: float) -> dict[str, float]:
    from server.core.db import Database

    url = f"sqlite:///{tmp / 'lock.db'}"
    first, second = Database(url), Database(url)
    t = time.perf_counter()
    with second.writing():
        free = time.perf_counter() - t
    inside = threading.Event()

    def holder() -> None:
        with first.writing():
            inside.set()
            time.sleep(hold)

    thread = threading.Thread(target=holder)
    thread.start()
    inside.wait(10)
    t = time.perf_counter()
    with second.writing():
        waited = time.perf_counter() - t
    thread.join()
    first.dispose()
    second.dispose()
    return {"lock free": free, "lock held": waited}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3, help="runs of every row; the median is kept")
    parser.add_argument("--hold", type=float, default=0.3, help="seconds the first writer holds the lock")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="vsearch-timings-"))
    runs: dict[str, list[float]] = {}
    server = ServerProcess(f"sqlite:///{tmp / 'timings.db'}", admin_token=ADMIN_TOKEN, log_path=tmp / "server.log",
                           extra_env=dict(LIMITS, VSEARCH_DATA_DIR=str(tmp / "data")),
                           extra_args=["--header-timeout", str(HEADER_TIMEOUT), "--keep-alive", "2",
                                       "--limit-concurrency", "48", "--max-pending", "20"])
    with server, httpx.Client(base_url=server.url, timeout=120) as http:
        for _ in range(args.repeats):
            for part in (uploads(http, tmp), health(server), bodies(server), writer_lock(tmp, args.hold)):
                for name, seconds in part.items():
                    runs.setdefault(name, []).append(seconds)
        rss_mb = rss_bytes(server.pid) / 2**20
    median = {name: statistics.median(xs) for name, xs in runs.items()}
    # each row against its baseline: the pair's first row, or a configured deadline the row should follow
    against = {"upload": "upload", "zip bomb": "upload", "big tensor": "upload", "health": "health",
               "health, idle": "health", "full body": "full body", "slow body": "full body",
               "lock free": "lock free", "lock held": "lock free"}
    deadline = {"slow body": ("body timeout", BODY_TIMEOUT), "lock held": ("hold", args.hold)}
    rows = []
    for name, seconds in median.items():
        row = {"row": name, "ms": 1e3 * seconds, "x_baseline": seconds / median[against[name]],
               "baseline": against[name]}
        if name in deadline:
            row["x_deadline"], row["deadline"] = seconds / deadline[name][1], deadline[name][0]
        rows.append(row)
    if args.json:
        print(json.dumps({"repeats": args.repeats, "rows": rows, "server_rss_mb": rss_mb}, indent=2))
        return 0
    print(f"median of {args.repeats} runs; 'x base' against the first row of each pair, measured in this run")
    print(f"{'row':<14}{'ms':>10}{'x base':>10}   against")
    for r in rows:
        extra = f"   {r['x_deadline']:.2f} x {r['deadline']}" if "x_deadline" in r else ""
        print(f"{r['row']:<14}{r['ms']:>10.1f}{r['x_baseline']:>10.2f}   {r['baseline']}{extra}")
    print(f"server RSS after the run: {rss_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
