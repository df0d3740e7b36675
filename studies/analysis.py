"""Human metrics from completed trials, in the same fields as `vsearch evaluate --json`.

Each participant who finished every trial is one run (thesis Table 4.1 human rows):
the run's SPL, success and length are computed over their trials, and the row reports
the mean ± std over participants.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from vsearch_core.metrics import RunMetrics, run_metrics, summarise


@dataclass(frozen=True)
class TrialOutcome:
    """One finished trial episode of one participant."""

    participant: str
    success: bool
    steps: int
    shortest: int


def participant_runs(trials: Iterable[TrialOutcome]) -> dict[str, RunMetrics]:
    by_person: dict[str, list[TrialOutcome]] = {}
    for t in trials:
        by_person.setdefault(t.participant, []).append(t)
    return {
        who: run_metrics([t.success for t in ts], [t.steps for t in ts], [t.shortest for t in ts])
        for who, ts in by_person.items()
    }


def human_summary(env: str, trials: Iterable[TrialOutcome], n_trials: int) -> dict | None:
    """`{"env", "agent": "human", "episodes", "runs", "spl", "success", "length"}` or None if nobody finished."""
    runs = participant_runs(trials)
    if not runs:
        return None
    stats = summarise(list(runs.values()))
    return {
        "env": env,
        "agent": "human",
        "episodes": n_trials,
        "runs": len(runs),
        "spl": stats["spl"],
        "success": stats["success"],
        "length": stats["length"],
    }
