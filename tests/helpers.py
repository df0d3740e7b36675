"""Small builders shared by the core tests."""

from __future__ import annotations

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
