"""Success, length and SPL (thesis 2.2.4, eq. 2.9) with the exact shortest search path."""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from .engine import move_distance


def shortest_search_length(start, target_cells, grid: tuple[int, int], wrap_cols: bool) -> int:
    """Fewest actions that find every target from `start`: moves plus one INDICATE per distinct cell.

    Brute force over visiting orders, which is exact and cheap for three targets. The path
    starts at `start`; the reference code let the start fall anywhere in the tour
    (docs/RULES.md §5.1).
    """
    cells = np.unique(np.asarray(target_cells, dtype=np.int64).reshape(-1, 2), axis=0)
    start = np.asarray(start, dtype=np.int64)
    best = None
    for order in itertools.permutations(range(len(cells))):
        path = np.vstack([start[None], cells[list(order)]])
        moves = int(move_distance(path[:-1], path[1:], grid[1], wrap_cols).sum())
        best = moves if best is None else min(best, moves)
    return (best or 0) + len(cells)


def episode_success(found: int, num_targets: int) -> bool:
    """An episode succeeds when every target has been found (docs/RULES.md §4.1): the one
    definition the engine's `terminated`, the replays, the server and the pages all agree with."""
    return int(found) >= int(num_targets)


def spl_term(success: bool, steps: int, shortest: int) -> float:
    """One episode's S·l/max(p, l)."""
    return float(success) * shortest / max(steps, shortest) if success else 0.0


class RunMetrics(NamedTuple):
    spl: float
    success: float
    length: float  # mean steps over successful episodes only (nan if none succeeded)


def run_metrics(successes: Iterable[bool], steps: Iterable[int], shortest: Iterable[int]) -> RunMetrics:
    s = np.asarray(list(successes), dtype=bool)
    p = np.asarray(list(steps), dtype=np.int64)
    short = np.asarray(list(shortest), dtype=np.int64)  # l in the SPL formula
    spl = np.where(s, short / np.maximum(p, short), 0.0)
    length = float(p[s].mean()) if s.any() else float("nan")
    return RunMetrics(float(spl.mean()), float(s.mean()), length)


def mean_std(values: Iterable[float | None]) -> dict[str, float | None]:
    """Mean and population std (numpy's default, the thesis's ±) of the finite values, and how many
    there were: a length is NaN (or None, read back from JSON) where a run won no episode."""
    finite = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=np.float64)
    if not finite.size:
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(finite.mean()), "std": float(finite.std()), "n": int(finite.size)}


def summarise(runs: list[RunMetrics]) -> dict[str, dict[str, float]]:
    """mean ± std across runs for each metric (population std, as numpy's default)."""
    out = {}
    for field in RunMetrics._fields:
        stats = mean_std(getattr(r, field) for r in runs)
        out[field] = {"mean": stats["mean"], "std": stats["std"]}
    return out
