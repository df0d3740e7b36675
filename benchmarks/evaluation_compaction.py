"""Evaluation with the batch compacted to the episodes still playing, against the full batch.

`evaluate` plays one episode per level in one batch until its longest episode ends. With a
success rate of 0.95 on 100 levels some episode nearly always runs to the 1,000-step limit
while the mean one ends near step 100, so the full batch runs the network about ten times as
often as there are steps played. `compact=True` (the default) runs it only for the episodes
still playing (`TrainedPolicy.act(active=...)`), padded to 16 rows. This script plays the same
levels both ways in the same run, checks the episodes are identical, and prints the ratio
(baseline: the full batch). The levels are validation levels; no test level is played.

    python benchmarks/evaluation_compaction.py [--levels 100] [--rows gaussian:spatial gaussian:temporal] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vsearch_core.agents.policy import load_policy  # noqa: E402
from vsearch_core.engine import ScenePool  # noqa: E402
from vsearch_core.envs.specs import make_spec, validation_levels  # noqa: E402
from vsearch_core.evaluation import evaluate  # noqa: E402


def timed(spec, kind: str, levels: list[int], compact: bool, pool: ScenePool) -> tuple[float, list]:
    """CPU seconds of one sampled run of the shipped policy, and its episodes."""
    policy = load_policy(kind, spec)
    start = time.process_time()
    records = evaluate(spec, policy, levels=levels, runs=1, seed=0, compact=compact, pool=pool).records[0]
    return time.process_time() - start, records


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--levels", type=int, default=100, help="validation levels per row")
    ap.add_argument("--rows", nargs="+", default=["gaussian:spatial", "gaussian:temporal"], metavar="ENV:AGENT",
                    help="shipped policies to play")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args()
    torch.set_num_threads(1)
    levels = validation_levels(args.levels)
    rows = []
    for item in args.rows:
        env, kind = item.split(":")
        spec = make_spec(env)
        pool = ScenePool(spec, len(levels) + 1)
        evaluate(spec, load_policy(kind, spec), levels=levels[:2], runs=1, pool=pool)  # build the scenes, warm up
        full_s, full = timed(spec, kind, levels, False, pool)
        compact_s, compact = timed(spec, kind, levels, True, pool)
        same = all((a.actions, a.steps, a.success) == (b.actions, b.steps, b.success) for a, b in zip(full, compact))
        steps = np.asarray([e.steps for e in full])
        rows.append({"env": env, "agent": kind, "levels": len(levels), "mean_steps": float(steps.mean()),
                     "max_steps": int(steps.max()), "full_cpu_s": full_s, "compact_cpu_s": compact_s,
                     "speedup": full_s / compact_s, "identical_episodes": same})
    if args.json:
        print(json.dumps({"baseline": "the full batch (compact=False)", "clock": "process CPU time", "rows": rows}, indent=1))
        return 0
    print("baseline: the full batch (compact=False), same levels, same run; clock: process CPU time, 1 torch thread")
    print(f"{'policy':<20} {'levels':>6} {'mean steps':>10} {'max':>5} {'full s':>8} {'compact s':>9} {'speed-up':>8}  identical")
    for r in rows:
        print(f"{r['env'] + ' ' + r['agent']:<20} {r['levels']:>6} {r['mean_steps']:>10.1f} {r['max_steps']:>5} "
              f"{r['full_cpu_s']:>8.2f} {r['compact_cpu_s']:>9.2f} {r['speedup']:>7.2f}x  {r['identical_episodes']}")
    return 0 if all(r["identical_episodes"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
