"""Small builders shared by the core tests."""

from __future__ import annotations

import multiprocessing
import time

import numpy as np

from vsearch_core.engine import SearchEngine
from vsearch_core.envs.specs import make_spec


def engine_with(targets, start, env="gaussian", grid=None, level=0) -> SearchEngine:
    """A B=1 engine on a real level, with its targets and start overwritten for a hand-made case."""
    spec = make_spec(env, grid)
    eng = SearchEngine(spec, 1)
    eng.reset(levels=[level])
    eng.targets[0] = np.asarray(targets, dtype=np.int64)
    eng.position[0] = eng.start[0] = np.asarray(start, dtype=np.int64)
    eng.visited[0] = False
    eng.visited[0, start[0], start[1]] = True
    return eng


def allowed_from_processes(spend, args: tuple, processes: int = 4) -> int:
    """How many spends `processes` spawned processes got in all, each running `spend(*args, start, out)`
    (released together once all have started, each putting its count on `out`): the shared-bucket race."""
    ctx = multiprocessing.get_context("spawn")
    start, out = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=spend, args=(*args, start, out)) for _ in range(processes)]
    for p in procs:
        p.start()
    time.sleep(1.0)  # all of them have imported and opened their store
    start.set()
    allowed = sum(out.get(timeout=60) for _ in procs)
    for p in procs:
        p.join(30)
    return allowed
