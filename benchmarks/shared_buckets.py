"""What a spend of the per-request rate limit costs: the file every worker shares against one
worker's own memory.

Times `take` per call for `server.core.limits.Buckets` (the in-memory baseline, what each worker
kept before), `server.core.shared_buckets.FileBuckets` (a flock and the mmap'd slot), the same
with a second process spending from the same file all the while (the lock contended, as with two
busy workers), and `server.core.quotas.SharedBuckets` (a database write per spend, what the rare
quotas use) for scale. Each with one hot client and with 1,000 clients in turn; every figure is
the median of `--repeats` rounds, interleaved, and each ratio is against the baseline of the
same run.

    python benchmarks/shared_buckets.py [--calls 20000] [--repeats 7] [--json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from server.core.db import Database  # noqa: E402
from server.core.limits import Buckets  # noqa: E402
from server.core.quotas import SharedBuckets  # noqa: E402
from server.core.shared_buckets import FileBuckets  # noqa: E402

RATE = 10**9  # never refuses: every call is a full spend (read, refill, write), the costly path


def per_call_us(take, keys: list[str], calls: int) -> float:
    started = time.perf_counter()
    for i in range(calls):
        take(keys[i % len(keys)])
    return 1e6 * (time.perf_counter() - started) / calls


def _contend(path: str, stop, ready) -> None:
    buckets = FileBuckets(path, RATE, period=2.0)
    ready.set()
    i = 0
    while not stop.is_set():
        buckets.take(f"10.9.{i % 250}.1")
        i += 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=20_000, help="takes per round (the database's: a hundredth)")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="vsearch-buckets-"))
    path = tmp / "rates.buckets"
    db = Database(f"sqlite:///{tmp / 'q.db'}")
    db.upgrade()
    stores = {"memory (Buckets, baseline)": Buckets(RATE, period=2.0, max_keys=20_000),
              "file (FileBuckets)": FileBuckets(path, RATE, period=2.0),
              "file, a second process spending": FileBuckets(path, RATE, period=2.0),
              "database (SharedBuckets)": SharedBuckets(db, "bench", RATE, period=2.0)}
    ctx = multiprocessing.get_context("spawn")
    rows = []
    for keys_name, keys in (("1 client", ["10.0.0.1"]), ("1,000 clients", [f"10.1.{i // 250}.{i % 250}" for i in range(1000)])):
        times: dict[str, list[float]] = {name: [] for name in stores}
        for _ in range(args.repeats):
            for name, store in stores.items():
                calls = args.calls // 100 if isinstance(store, SharedBuckets) else args.calls
                other = None
                if "second process" in name:
                    stop, ready = ctx.Event(), ctx.Event()
                    other = ctx.Process(target=_contend, args=(str(path), stop, ready), daemon=True)
                    other.start()
                    ready.wait(60)
                times[name].append(per_call_us(store.take, keys, calls))
                if other is not None:
                    stop.set()
                    other.join(10)
        base = statistics.median(times["memory (Buckets, baseline)"])
        for name, samples in times.items():
            median = statistics.median(samples)
            rows.append({"clients": keys_name, "store": name, "us_per_take": median, "ratio": median / base})
    db.dispose()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'clients':<14} {'store':<34} {'µs / take':>10} {'× memory':>9}")
    for row in rows:
        print(f"{row['clients']:<14} {row['store']:<34} {row['us_per_take']:>10.2f} {row['ratio']:>9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
