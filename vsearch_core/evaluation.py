"""Play a policy on a set of levels through the engine and score it (docs/RULES.md §4 protocol)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .behaviour import search_behaviour
from .engine import ScenePool, SearchEngine, SearcherView
from .envs.specs import NUM_TEST_LEVELS, NUM_TEST_RUNS, EnvSpec, test_levels
from .metrics import RunMetrics, run_metrics, summarise
from .replay import Replay


class Policy(Protocol):
    """Anything that plays: baselines and trained agents alike. A policy sees a `SearcherView`
    of the episodes, never the engine and its targets; a baseline that declares
    `uses_oracle_detector = True` is granted `target_here`."""

    name: str

    def reset(self, searcher: SearcherView, seed: int | None = None) -> None: ...

    def act(
        self, searcher: SearcherView, image: np.ndarray, position: np.ndarray, episode_start: np.ndarray
    ) -> np.ndarray: ...


ProgressFn = Callable[[int], None]
LENGTH_PERCENTILES = (10, 25, 50, 75, 90, 99)


def play_episodes(
    engine: SearchEngine,
    policy: Policy,
    levels: Sequence[int],
    seed: int,
    *,
    record_memory: bool = False,
    on_episode_done: ProgressFn | None = None,
    compact: bool = True,
) -> list[Replay]:
    """Play one episode per level in parallel (engine batch = len(levels)) until all end.

    The batch runs until its longest episode ends (often the step limit), so with `compact` a
    policy that can (`plays_a_subset`) is asked to act for the episodes still playing only: the
    same actions, without running a network for episodes already over.
    """
    spec = engine.spec
    assert engine.num_envs == len(levels), "the engine batch must equal the number of levels"
    image, position = engine.reset(levels=list(levels))
    searcher = SearcherView(engine, oracle=getattr(policy, "uses_oracle_detector", False))
    policy.reset(searcher, seed=seed)
    b = engine.num_envs
    actions_log: list[np.ndarray] = []
    positions_log = [position.copy()]
    found_log: list[np.ndarray] = []
    reward_log: list[np.ndarray] = []
    memory_log = [] if record_memory and hasattr(policy, "memory") else None
    finished_at = np.full(b, -1, dtype=np.int64)
    first = np.ones(b, dtype=bool)
    subsets = compact and getattr(policy, "plays_a_subset", False)
    while (finished_at < 0).any():
        live = {"active": finished_at < 0} if subsets else {}
        actions = policy.act(searcher, image, position, first, **live)
        if memory_log is not None:  # the map after this step's write, [B, C, H, W]
            memory_log.append(np.asarray(policy.memory()).copy())
        result = engine.step(actions)
        image, position = result.image, result.position
        actions_log.append(np.asarray(actions).copy())
        positions_log.append(position.copy())
        found_log.append(result.found_now.copy())
        reward_log.append(np.asarray(result.reward, dtype=np.float64).copy())
        first = np.zeros(b, dtype=bool)
        newly = (result.terminated | result.truncated) & (finished_at < 0)
        finished_at[newly] = engine.steps[newly]
        if on_episode_done is not None and newly.any():
            on_episode_done(int(newly.sum()))

    acts = np.stack(actions_log)  # [T, B]
    poss = np.stack(positions_log)  # [T+1, B, 2]
    founds = np.stack(found_log)  # [T, B]
    rewards = np.stack(reward_log)  # [T, B]
    records = []
    for i, level in enumerate(levels):
        n = int(finished_at[i])
        mem = None
        if memory_log is not None:
            maps = [m[i] for m in memory_log[:n]]
            mem = np.stack([np.zeros_like(maps[0])] + maps)  # memory is zeroed at the episode start
        records.append(
            Replay(
                env=spec.name,
                grid=spec.grid,
                level=int(level),
                player="agent",
                agent=policy.name,
                seed=int(seed),
                actions=[int(a) for a in acts[:n, i]],
                positions=[(int(r), int(c)) for r, c in poss[: n + 1, i]],
                found_steps=[t + 1 for t in range(n) for _ in range(int(founds[t, i]))],
                target_cells=[(int(r), int(c)) for r, c in engine.targets[i]],
                rewards=[float(r) for r in rewards[:n, i]],
                memory=mem,
            )
        )
    return records


@dataclass
class Evaluation:
    """The Table-4.1 protocol's outcome: per-run metrics and their mean ± std."""

    env: str
    grid: tuple[int, int]
    agent: str
    episodes: int
    runs: int
    per_run: list[RunMetrics]
    records: list[list[Replay]]

    def summary(self, *, level_uncertainty: bool = False) -> dict:
        """Each metric's mean and std over runs; with `level_uncertainty`, also its standard error over levels."""
        stats = summarise(self.per_run)
        if level_uncertainty:
            for metric, extra in self.level_uncertainty().items():
                stats[metric] = {**stats[metric], **extra}
        return {
            "env": self.env,
            "agent": self.agent,
            "episodes": self.episodes,
            "runs": self.runs,
            "spl": stats["spl"],
            "success": stats["success"],
            "length": stats["length"],
        }

    def length_distribution(self) -> dict[str, float | int | None]:
        """Percentiles of the successful episodes' lengths, pooled over runs.

        The mean length can hide a tail: a policy shorter than a baseline on most levels
        can still lose on the mean through a few episodes several times the median.
        `share_over_2x_median` is the fraction of those episodes longer than twice it.
        """
        won = np.asarray([e.steps for run in self.records for e in run if e.success], dtype=np.float64)
        if won.size == 0:
            return {"n": 0, **{f"p{q}": None for q in LENGTH_PERCENTILES}, "max": None, "share_over_2x_median": None}
        pct = np.percentile(won, LENGTH_PERCENTILES)
        median = float(np.median(won))
        return {
            "n": int(won.size),
            **{f"p{q}": float(v) for q, v in zip(LENGTH_PERCENTILES, pct)},
            "max": float(won.max()),
            "share_over_2x_median": float((won > 2 * median).mean()),
        }

    def behaviour(self) -> dict[str, dict]:
        """Where the steps went (`vsearch_core.behaviour`), pooled over runs: over every
        episode, and over the successful ones longer than twice the median (the tail that
        `length_distribution` shows), so the two can be told apart."""
        episodes = [e for run in self.records for e in run]
        won = [e.steps for e in episodes if e.success]
        cut = 2 * float(np.median(won)) if won else np.inf
        return {
            "all": search_behaviour(episodes),
            "over_2x_median": search_behaviour(e for e in episodes if e.success and e.steps > cut),
        }

    def per_level_lengths(self) -> np.ndarray:
        """Each level's length, averaged over the runs that solved it (NaN where none did)."""
        out = np.full(self.episodes, np.nan)
        for i in range(self.episodes):
            won = [run[i].steps for run in self.records if run[i].success]
            if won:
                out[i] = float(np.mean(won))
        return out

    def level_uncertainty(self) -> dict[str, dict[str, float | int | None]]:
        """The standard error over levels of each metric (docs/RULES.md §4.3).

        Each level's value is first averaged over the runs (length: over the runs that
        succeeded there); `sd_levels` is the spread of those per-level values and `se`
        = sd_levels / sqrt(levels). It measures how much the choice of levels moves the
        mean, which the std over runs (same levels every run) does not.
        """
        per_level: dict[str, list[float]] = {"spl": [], "success": [], "length": []}
        for i in range(self.episodes):
            eps = [run[i] for run in self.records]
            per_level["spl"].append(float(np.mean([e.spl for e in eps])))
            per_level["success"].append(float(np.mean([e.success for e in eps])))
        lengths = self.per_level_lengths()
        per_level["length"] = [float(v) for v in lengths[~np.isnan(lengths)]]
        out = {}
        for metric, values in per_level.items():
            v = np.asarray(values, dtype=np.float64)
            sd = float(v.std(ddof=1)) if v.size > 1 else None
            out[metric] = {"se": None if sd is None else sd / float(np.sqrt(v.size)), "sd_levels": sd, "n_levels": int(v.size)}
        return out


def evaluate(
    spec: EnvSpec,
    policy: Policy,
    *,
    episodes: int = NUM_TEST_LEVELS,
    runs: int = NUM_TEST_RUNS,
    levels: Sequence[int] | None = None,
    seed: int = 0,
    record_memory: bool = False,
    on_episode_done: ProgressFn | None = None,
    on_run_done: Callable[[int, list[Replay]], None] | None = None,
    pool: ScenePool | None = None,
    compact: bool = True,
) -> Evaluation:
    """Run the protocol: the same levels in every run, runs differing only in the policy seed.

    `pool` (capacity above the number of levels) lets several evaluations on one spec
    build each scene once.
    """
    levels = list(levels) if levels is not None else test_levels(episodes)
    if pool is not None and pool.capacity <= len(levels):
        raise ValueError(f"the shared pool holds {pool.capacity} scenes; {len(levels)} levels need {len(levels) + 1}")
    # the pool keeps scenes across runs
    engine = SearchEngine(spec, len(levels), pool_capacity=len(levels) + 1, pool=pool)
    per_run, all_records = [], []
    for run in range(runs):
        records = play_episodes(
            engine, policy, levels, seed + run, record_memory=record_memory, on_episode_done=on_episode_done,
            compact=compact,
        )
        per_run.append(run_metrics([r.success for r in records], [r.steps for r in records], [r.shortest for r in records]))
        all_records.append(records)
        if on_run_done is not None:
            on_run_done(run, records)
    return Evaluation(spec.name, spec.grid, policy.name, len(levels), runs, per_run, all_records)
