"""Paired comparison of two agents on the same levels (docs/RULES.md §4.5).

Two agents played on one set of levels give each level a pair of values. Their difference
is taken level by level, so a hard level costs both agents the same and cancels, and the
95 % interval comes from a bootstrap that resamples levels (and, where an agent has several
training seeds, its seeds as well). The verdict reads that interval, not the two means.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .evaluation import Evaluation

METRICS = ("length", "spl", "success")
LOWER_IS_BETTER = {"length": True, "spl": False, "success": False}
RESAMPLES = 10_000
CONFIDENCE = 0.95


def per_level_values(evaluation: Evaluation) -> dict[str, np.ndarray]:
    """Each level's length, SPL and success, averaged over the evaluation's runs.

    Length here counts every episode, a failed one at the steps it took (the step limit),
    so that an agent cannot shorten its paired length by failing; Table 4.1's length,
    over successful episodes only, is the same wherever both agents always succeed.
    """
    steps = np.asarray([[e.steps for e in run] for run in evaluation.records], dtype=np.float64)
    success = np.asarray([[e.success for e in run] for run in evaluation.records], dtype=np.float64)
    shortest = np.asarray([[e.shortest for e in run] for run in evaluation.records], dtype=np.float64)
    spl = np.where(success > 0, shortest / np.maximum(steps, shortest), 0.0)
    return {"length": steps.mean(axis=0), "spl": spl.mean(axis=0), "success": success.mean(axis=0)}


@dataclass(frozen=True)
class PairedDifference:
    """mean(a) - mean(b) over the same levels, with its bootstrap interval and verdict for `a`."""

    metric: str
    a: float
    b: float
    difference: float
    low: float
    high: float
    levels: int
    seeds: tuple[int, int]

    @property
    def verdict(self) -> str:
        """better / worse when the whole interval lies on one side of 0, else tie."""
        if self.low > 0 or self.high < 0:
            a_higher = self.low > 0
            return "worse" if a_higher == LOWER_IS_BETTER[self.metric] else "better"
        return "tie"

    def as_dict(self) -> dict:
        return {"metric": self.metric, "a": self.a, "b": self.b, "difference": self.difference,
                "ci95": [self.low, self.high], "verdict": self.verdict, "levels": self.levels,
                "seeds": list(self.seeds)}


def paired_bootstrap(a: np.ndarray, b: np.ndarray, *, metric: str = "length", resamples: int = RESAMPLES,
                     confidence: float = CONFIDENCE, seed: int = 0) -> PairedDifference:
    """The paired difference of `a` and `b`, each (seeds, levels) or (levels,), with a percentile interval.

    Each resample draws the levels with replacement, the same draw for both agents (the
    pairing), and each agent's training seeds with replacement, apart (seeds are not
    paired). One seed is one network: the interval then covers the choice of levels only.
    """
    a, b = np.atleast_2d(np.asarray(a, dtype=np.float64)), np.atleast_2d(np.asarray(b, dtype=np.float64))
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"paired values need the same levels: {a.shape[1]} against {b.shape[1]}")
    if a.shape[1] < 2:
        raise ValueError("a paired bootstrap needs at least 2 levels")
    if np.isnan(a).any() or np.isnan(b).any():
        raise ValueError("per-level values must not be NaN")
    levels = a.shape[1]
    rng = np.random.default_rng(seed)
    diffs = np.empty(resamples)
    chunk = max(1, 2_000_000 // levels)  # bounded memory on large level sets
    for start in range(0, resamples, chunk):
        n = min(chunk, resamples - start)
        picks = rng.integers(0, levels, size=(n, levels))
        a_seed = a[rng.integers(0, a.shape[0], size=(n, a.shape[0]))].mean(axis=1)  # (n, levels)
        b_seed = b[rng.integers(0, b.shape[0], size=(n, b.shape[0]))].mean(axis=1)
        diffs[start:start + n] = (np.take_along_axis(a_seed, picks, axis=1).mean(axis=1)
                                  - np.take_along_axis(b_seed, picks, axis=1).mean(axis=1))
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(diffs, [tail, 100 - tail])
    mean_a, mean_b = float(a.mean()), float(b.mean())
    return PairedDifference(metric, mean_a, mean_b, mean_a - mean_b, float(low), float(high), levels,
                            (a.shape[0], b.shape[0]))


def compare_values(a: Sequence[dict[str, np.ndarray]], b: Sequence[dict[str, np.ndarray]], *,
                   resamples: int = RESAMPLES, seed: int = 0) -> list[PairedDifference]:
    """Every metric's paired difference; `a` and `b` hold one `per_level_values` per training seed."""
    return [paired_bootstrap(np.stack([s[m] for s in a]), np.stack([s[m] for s in b]), metric=m,
                             resamples=resamples, seed=seed) for m in METRICS]


def _check_played(result: Evaluation, name: str, levels: Sequence[int], runs: int, seed: int) -> None:
    """Refuse an evaluation played on other levels or run seeds than the comparison's."""
    got = [[(r.level, r.seed) for r in run] for run in result.records]
    want = [[(int(level), seed + run) for level in levels] for run in range(runs)]
    if got != want:
        raise ValueError(f"the play given for {name} is not of these {len(levels)} levels and runs "
                         f"{seed}..{seed + runs - 1}; leave it out to play it here")


def shown_path(name: str) -> str:
    """An agent as a report names it: a file under the working directory by its relative path, so a
    committed report does not carry the path of the machine that wrote it."""
    path = Path(name)
    if path.is_absolute() and path.is_relative_to(Path.cwd()):
        return str(path.relative_to(Path.cwd()))
    return name


def compare_agents(spec, groups: Sequence[Sequence[str]], levels: Sequence[int], *, labels: tuple[str, str],
                   levels_label: str, runs: int = 3, seed: int = 0, resamples: int = RESAMPLES,
                   deterministic: bool = False, device: str = "cpu", command: str = "",
                   progress: Callable[[int], None] | None = None,
                   played: Sequence[Sequence[Evaluation | None]] | None = None) -> tuple[list[PairedDifference], dict]:
    """Play both sides on the same levels and report their paired differences (`vsearch compare`).

    `groups` holds each side's agents: a baseline or policy name, or one checkpoint per training
    seed. Every agent plays `runs` runs (seeds seed..seed+runs-1) of every level, each scene built
    once for all of them. Returns the differences and the report that `vsearch compare --out`
    writes: per-level values, the level ids and, as `generated_by`, `command`.

    `played` (shaped like `groups`, None where an agent is still to play) holds evaluations
    already played with these settings, e.g. a ship's test play, used instead of replaying them;
    each is checked against the levels and run seeds it must have.
    """
    from .engine import ScenePool
    from .evaluation import evaluate
    from .generated import generated_by
    from .policies import make_policy

    policies = [[make_policy(name, spec, deterministic=deterministic, device=device) for name in g] for g in groups]
    pool = ScenePool(spec, len(levels) + 1)
    values: list[list[dict]] = [[], []]
    for side, group in enumerate(policies):
        for i, policy in enumerate(group):
            result = played[side][i] if played else None
            if result is None:
                result = evaluate(spec, policy, runs=runs, levels=levels, seed=seed, on_episode_done=progress, pool=pool)
            else:
                _check_played(result, groups[side][i], levels, runs, seed)
            values[side].append(per_level_values(result))
    rows = compare_values(values[0], values[1], resamples=resamples, seed=seed)
    report = {
        "generated_by": generated_by(command),
        "env": spec.name, "grid": list(spec.grid), "levels": levels_label, "level_ids": [str(v) for v in levels],
        "runs": runs, "deterministic": deterministic, "resamples": resamples, "bootstrap_seed": seed,
        "a": {"agent": labels[0], "seeds": [shown_path(g) for g in groups[0]]},
        "b": {"agent": labels[1], "seeds": [shown_path(g) for g in groups[1]]},
        "metrics": {r.metric: r.as_dict() for r in rows},
        "per_level": {side: [{m: v[m].tolist() for m in v} for v in values[i]] for i, side in enumerate(("a", "b"))},
    }
    return rows, report


def reread_report(report: dict, *, by_seed: bool = False) -> tuple[list[PairedDifference], list[list[PairedDifference]]]:
    """A written comparison (`compare_agents`' report, e.g. a ship's verdict file) recomputed from its
    per-level values, nothing replayed: the whole comparison with the file's resamples and bootstrap
    seed, so that it reproduces the file's intervals, and with `by_seed` each of A's seeds alone
    against B. The per-seed figures are descriptive: the declared verdict of a row is the whole one."""
    try:
        per_level, resamples = report["per_level"], int(report["resamples"])
        a = [{m: np.asarray(v[m], dtype=np.float64) for m in METRICS} for v in per_level["a"]]
        b = [{m: np.asarray(v[m], dtype=np.float64) for m in METRICS} for v in per_level["b"]]
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"not a comparison report with per-level values (vsearch compare --out): {err!r}") from None
    if not a or not b:
        raise ValueError("the report has no per-level values for one side")
    seed = int(report.get("bootstrap_seed", 0))  # reports written before the key used the run seed, 0
    whole = compare_values(a, b, resamples=resamples, seed=seed)
    alone = [compare_values([s], b, resamples=resamples, seed=seed) for s in a] if by_seed else []
    return whole, alone
