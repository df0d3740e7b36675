"""Environment throughput: the batched engine against gymnasium's SyncVectorEnv.

Both step the same rules on the same levels with random actions; a step counts one
64×64 observation image handed out. Scenes are generated before timing (shared by
both sides), and level set-ups per second are measured on their own.

    python benchmarks/env_throughput.py [--json] [--seconds 2] [--envs gaussian terrain camera]
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

from vsearch_core.engine import ScenePool, SearchEngine
from vsearch_core.envs import SearchEnv, make_spec

DISTINCT_LEVELS = {"gaussian": 256, "terrain": 256, "camera": 32}


def engine_sps(spec, batch: int, pool: ScenePool, levels: np.ndarray, seconds: float) -> float:
    eng = SearchEngine(spec, batch, pool=pool)
    rng = np.random.default_rng(0)
    eng.reset(levels=rng.choice(levels, batch))
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        res = eng.step(rng.integers(0, 5, batch))
        done = res.terminated | res.truncated
        if done.any():
            eng.reset(levels=rng.choice(levels, int(done.sum())), mask=done)
        steps += batch
    return steps / (time.perf_counter() - t0)


class PinnedLevels(gym.Wrapper):
    """Resets (autoresets included) play one of the pre-generated levels, as the engine side does."""

    def __init__(self, env: gym.Env, levels: np.ndarray, rng: np.random.Generator):
        super().__init__(env)
        self.levels, self.rng = levels, rng

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options={"level": int(self.rng.choice(self.levels))})


def sync_sps(spec, batch: int, pool: ScenePool, levels: np.ndarray, seconds: float) -> float:
    rng = np.random.default_rng(0)
    fns = [lambda: PinnedLevels(SearchEnv(spec.name, spec.grid, pool=pool), levels, rng) for _ in range(batch)]
    venv = gym.vector.SyncVectorEnv(fns)
    venv.reset()
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        venv.step(rng.integers(0, 5, batch))
        steps += batch
    venv.close()
    return steps / (time.perf_counter() - t0)


def levels_per_s(spec, n: int) -> float:
    t0 = time.perf_counter()
    for lv in range(n):
        spec.generate(10_000 + lv)
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print a JSON list instead of a table")
    ap.add_argument("--seconds", type=float, default=2.0, help="timing window per measurement")
    ap.add_argument("--envs", nargs="+", default=["gaussian", "terrain", "camera"])
    ap.add_argument("--batches", nargs="+", type=int, default=[64, 1024])
    args = ap.parse_args()
    rows = []
    for name in args.envs:
        spec = make_spec(name)
        n_levels = DISTINCT_LEVELS[name]
        pool = ScenePool(spec, n_levels + 1)
        levels = np.arange(n_levels)
        for lv in levels:
            pool.release(pool.acquire(int(lv)))
        lps = levels_per_s(spec, 5 if name == "camera" else 20)
        for batch in args.batches:
            eng = engine_sps(spec, batch, pool, levels, args.seconds)
            sync = sync_sps(spec, batch, pool, levels, args.seconds)
            rows.append(
                {
                    "env": name,
                    "batch": batch,
                    "engine_steps_per_s": round(eng, 1),
                    "sync_steps_per_s": round(sync, 1),
                    "ratio": round(eng / sync, 2),
                    "levels_per_s": round(lps, 2),
                }
            )
    if args.json:
        print(json.dumps(rows))
        return
    print("baseline: gymnasium SyncVectorEnv over the single SearchEnv, same levels, same process")
    print(f"{'env':<10}{'batch':>6}{'engine steps/s':>16}{'sync steps/s':>14}{'ratio':>8}{'levels/s':>10}")
    for r in rows:
        print(f"{r['env']:<10}{r['batch']:>6}{r['engine_steps_per_s']:>16,.0f}{r['sync_steps_per_s']:>14,.0f}{r['ratio']:>7.1f}×{r['levels_per_s']:>10.1f}")


if __name__ == "__main__":
    main()
