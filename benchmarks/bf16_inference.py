"""Agent inference under bfloat16 autocast against float32, on this machine's CPU.

The campaign trains with `bf16=True`. On a CPU with AVX-512 BF16 or AMX that is about twice
as fast; on one without, torch emulates bfloat16 and autocast is several times slower, so
`bf16=True` runs float32 there (`vsearch_core.agents.encoder.native_bf16`). This script
times one no-grad forward step of a fresh agent at several batch sizes with the autocast
forced on and forced off, in the same run, and prints the ratio (baseline: float32).

    python benchmarks/bf16_inference.py [--batches 1 16 64] [--repeats 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vsearch_core.agents import encoder  # noqa: E402
from vsearch_core.agents.actor_critic import make_agent  # noqa: E402


def step_seconds(kind: str, batch: int, bf16: bool, repeats: int) -> float:
    """Median seconds of one forward step with the autocast forced `bf16`."""
    native = encoder.native_bf16
    encoder.native_bf16 = lambda _device: bf16
    try:
        torch.manual_seed(0)
        agent = make_agent(kind, (10, 10), bf16=True).eval()
        image = torch.randint(0, 256, (batch, 64, 64, 3), dtype=torch.uint8)
        position = torch.randint(0, 10, (batch, 2))
        start = torch.ones(batch, dtype=torch.bool)
        state = agent.initial_state(batch)
        times = []
        with torch.no_grad():
            agent((image, position), state, start)  # warm-up
            for _ in range(repeats):
                t = time.perf_counter()
                agent((image, position), state, start)
                times.append(time.perf_counter() - t)
        return sorted(times)[len(times) // 2]
    finally:
        encoder.native_bf16 = native


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64], help="batch sizes to time")
    ap.add_argument("--repeats", type=int, default=20, help="timed steps per cell (the median is shown)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    for kind in ("temporal", "spatial"):
        for batch in args.batches:
            fp32 = step_seconds(kind, batch, False, args.repeats)
            bf16 = step_seconds(kind, batch, True, args.repeats)
            rows.append({"agent": kind, "batch": batch, "fp32_ms": 1e3 * fp32, "bf16_ms": 1e3 * bf16,
                         "bf16_x_fp32": bf16 / fp32})
    native = encoder.native_bf16("cpu")
    result = {"cpu_capability": torch.backends.cpu.get_cpu_capability(), "native_bf16": native, "rows": rows,
              "cpus": os.cpu_count(), "load_average": os.getloadavg()}
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"one no-grad forward step, 1 torch thread; CPU {result['cpu_capability']}, native bf16: {native}, "
          f"load average {os.getloadavg()[0]:.1f}")
    print("baseline: float32 (autocast off), same agent, same run")
    print(f"{'agent':<10}{'batch':>6}{'fp32 ms':>10}{'bf16 ms':>10}{'bf16 × fp32':>13}")
    for r in rows:
        print(f"{r['agent']:<10}{r['batch']:>6}{r['fp32_ms']:>10.2f}{r['bf16_ms']:>10.2f}{r['bf16_x_fp32']:>13.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
