"""`vsearch plot lengths`: how episode lengths spread, agent beside agent, on the same levels.

A mean length can hide a tail: a policy shorter than the exhaustive sweep on most levels
can still lose on the mean through a few episodes several times its median. The figure
shows each agent's distribution of successful lengths (an empirical CDF), and, level by
level, how much longer or shorter each agent was than the first one named.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..evaluation import Evaluation
from ..extras import pyplot
from ..generated import generated_by, png_metadata


@dataclass(frozen=True)
class LengthComparison:
    """One agent's lengths beside the reference agent's (the first one named)."""

    agent: str
    success: float
    mean: float | None
    median: float | None
    p90: float | None
    share_over_2x_median: float | None
    shorter_share: float | None  # levels where it was shorter than the reference, of those both solved
    longer_share: float | None


def won_lengths(result: Evaluation) -> np.ndarray:
    return np.asarray([e.steps for run in result.records for e in run if e.success], dtype=np.float64)


def compare_lengths(results: list[Evaluation]) -> list[LengthComparison]:
    """The figures the plot draws, for each evaluation against the first (all on the same levels)."""
    levels = {tuple(e.level for e in r.records[0]) for r in results}
    if len(levels) != 1:
        raise ValueError("the evaluations must be on the same levels")
    reference = results[0].per_level_lengths()
    rows = []
    for r in results:
        won = won_lengths(r)
        dist = r.length_distribution()
        mine = r.per_level_lengths()
        both = ~np.isnan(mine) & ~np.isnan(reference)
        rows.append(LengthComparison(
            agent=r.agent,
            success=won.size / sum(len(run) for run in r.records),
            mean=float(won.mean()) if won.size else None,
            median=dist["p50"],
            p90=dist["p90"],
            share_over_2x_median=dist["share_over_2x_median"],
            shorter_share=float((mine[both] < reference[both]).mean()) if both.any() else None,
            longer_share=float((mine[both] > reference[both]).mean()) if both.any() else None,
        ))
    return rows


def plot_lengths(results: list[Evaluation], out: Path, *, title: str = "") -> Path:
    """Left: each agent's empirical CDF of successful lengths, median and mean marked. Right
    (with two or more agents): each level's length minus the first agent's, sorted."""
    plt = pyplot()
    rows = compare_lengths(results)
    panels = 2 if len(results) > 1 else 1
    fig, axes = plt.subplots(1, panels, figsize=(6.2 * panels, 4.4), squeeze=False)
    ax = axes[0][0]
    for r, row, colour in zip(results, rows, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 4):
        won = np.sort(won_lengths(r))
        if not won.size:
            continue
        ax.step(won, np.arange(1, won.size + 1) / won.size, where="post", color=colour,
                label=f"{row.agent}: mean {row.mean:.1f}, median {row.median:.0f}, p90 {row.p90:.0f}"
                      f" (success {row.success:.2f})")
        ax.axvline(row.mean, color=colour, linestyle=":", linewidth=1)
    tails = [np.percentile(w, 99) for w in map(won_lengths, results) if w.size]
    if tails:  # the body of every distribution, not one agent's longest episodes, sets the scale
        ax.set_xlim(0, 1.05 * max(tails))
    ax.set_xlabel("steps of a successful episode (up to the largest p99)")
    ax.set_ylabel("share of successful episodes (CDF)")
    ax.set_ylim(0, 1.01)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("episode lengths (dotted: the mean)", fontsize=10)
    if panels == 2:
        ax = axes[0][1]
        reference = results[0].per_level_lengths()
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"] * 4
        for r, row, colour in zip(results[1:], rows[1:], colours[1:]):
            diff = r.per_level_lengths() - reference
            diff = np.sort(diff[~np.isnan(diff)])
            if not diff.size:
                continue
            ax.plot(np.arange(diff.size) / max(diff.size - 1, 1), diff, color=colour,
                    label=f"{row.agent}: shorter on {row.shorter_share:.0%}, longer on {row.longer_share:.0%}")
        ax.axhline(0, color="black", linewidth=0.8)
        ax.set_xlabel("levels, sorted by the difference")
        ax.set_ylabel(f"steps minus {results[0].agent}'s")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
        ax.set_title(f"level by level, against {results[0].agent}", fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    written_by = shlex.join(["vsearch", "plot", "lengths", "--env", results[0].env, "--agents", *(r.agent for r in results),
                             "--out", str(out)])
    fig.savefig(out, dpi=110, metadata=png_metadata(out, generated_by(written_by)))
    plt.close(fig)
    return out
