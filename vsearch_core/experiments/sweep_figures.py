"""`vsearch experiment plot`: the thesis's Figures 4.1 and 4.2 from the sweeps' trial folders.

Both figures are drawn as the thesis draws them: episode length (top) and success rate
(bottom) against environment steps, one column per cell, one colour per agent, the mean
± std over the cell's seeds. Dotted beside each: the thesis authors' own training curve of
that cell (mean over their seeds, `reference_sweeps.csv`), drawn to our budget, so that a
reader compares the two at the same experience; the JSON gives its value where ours ends.
- Fig. 4.1 (`vsearch experiment scaling`): one column per gaussian grid side; the curve is
  training play (progress.csv).
- Fig. 4.2 (`vsearch experiment generalization`): one column per terrain training-set size;
  solid is play on the limited training set (progress.csv), dashed play on held-out
  validation levels, the unlimited distribution (validation.csv; never the test levels).

A trial still training is drawn as far as it got. The budget (steps per trial and seeds per
cell, beside the thesis's 25M × 4 or × 3) is written on the figure and in its JSON, and each
curve that was still improving at its end is flagged there: the figures never extrapolate.
"""

from __future__ import annotations

import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..envs.specs import SpecError
from ..extras import pyplot
from ..generated import generated_by, png_metadata
from .curves import csv_rows, curve, smoothed
from .sweeps import HELDOUT_EVERY
from .thesis_sweeps import FIGURES, reference_curve

THESIS_STEPS = 25_000_000
STILL_IMPROVING = 0.03
"""A curve whose mean length over the last tenth of its steps is more than 3 % below the tenth
before it is flagged "still improving": it had not converged when its budget ran out."""
POINTS = 120
SMOOTH_STEPS = HELDOUT_EVERY
"""training curves are smoothed over this many env steps: the held-out cadence"""
AGENT_COLOURS = {"temporal": "tab:blue", "spatial": "tab:orange"}


@dataclass
class Trial:
    """One trial folder: its config and its curves as (steps, values) arrays."""

    path: Path
    config: dict
    train: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    heldout: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    steps_done: int = 0
    """the last logged step (progress.csv), whether or not an episode ended in that iteration"""


def _curves(rows: list[dict[str, str]], names: dict[str, str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{our name: (steps, values)} of the log's columns that have any value."""
    return {ours: c for ours, column in names.items() if len((c := curve(rows, column))[0])}


def _failures_counted(rows: list[dict[str, str]], config: dict) -> list[dict[str, str]]:
    """Validation rows with `length_all`: the mean length of every episode, a failure at the step cap, as
    the training curve counts it. validation.csv's `sampled_length` averages successful episodes
    only, and a held-out curve drawn from it would sit below the training one for that reason
    alone. Exact: a validation episode fails only by reaching the cap."""
    from ..envs.specs import make_spec

    cap = make_spec(config.get("env", "gaussian"), config.get("grid")).max_steps
    out = []
    for row in rows:
        success = row.get("sampled_success")
        if success in (None, "", "nan"):
            continue
        won, length = float(success), row.get("sampled_length")
        mean_won = float(length) if won > 0 and length not in (None, "", "nan") else 0.0
        out.append({**row, "length_all": str(won * mean_won + (1 - won) * cap)})
    return out


def read_trial(path: Path) -> Trial:
    config_path = path / "config.json"
    if not config_path.is_file():
        raise SpecError(f"{path} has no config.json; is it a trial folder of `vsearch experiment scaling|generalization`?")
    trial = Trial(path, json.loads(config_path.read_text()))
    progress = csv_rows(path / "progress.csv")
    trial.train = _curves(progress, {"episode_length": "episode_length", "success": "success"})
    trial.heldout = _curves(_failures_counted(csv_rows(path / "validation.csv"), trial.config),
                            {"episode_length": "length_all", "success": "sampled_success"})
    trial.steps_done = int(float(progress[-1]["global_step"])) if progress else 0
    return trial


def find_trials(sweep_dirs: list[Path]) -> list[Trial]:
    """Every trial folder (one holding config.json) directly under the sweep folders given."""
    trials = []
    for sweep in sweep_dirs:
        if not sweep.is_dir():
            raise SpecError(f"{sweep} is not a folder; give the --out folder of a sweep")
        trials += [read_trial(p) for p in sorted(sweep.iterdir()) if (p / "config.json").is_file()]
    if not trials:
        raise SpecError(f"no trial folders (with config.json) under {', '.join(map(str, sweep_dirs))}")
    return trials


def cell_of(trial: Trial, figure: str) -> int | None:
    """The column a trial belongs to: its grid side, or its training-set size (None: unlimited)."""
    value = trial.config.get(FIGURES[figure]["cell"])
    if FIGURES[figure]["cell"] == "grid":
        return int(value[0] if isinstance(value, list) else value) if value else 10
    return int(value) if value else None


def band(curves: list[tuple[np.ndarray, np.ndarray]], smooth_steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and std over seeds on a common step grid (up to where the shortest seed got), each curve
    first smoothed by a trailing mean over `smooth_steps` env steps (0: none), whatever its rollout size."""
    def window(steps: np.ndarray) -> int:
        return max(1, round(smooth_steps / float(np.median(np.diff(steps))))) if len(steps) > 1 else 1

    curves = [(s, smoothed(v, window(s))) for s, v in curves]
    start, end = max(s[0] for s, _ in curves), min(s[-1] for s, _ in curves)
    grid = np.linspace(start, end, POINTS) if end > start else np.array([end])
    ys = np.stack([np.interp(grid, s, v) for s, v in curves])
    return grid, ys.mean(axis=0), ys.std(axis=0)


def still_improving(steps: np.ndarray, lengths: np.ndarray) -> bool:
    """The declared convergence rule (STILL_IMPROVING) on a mean length curve."""
    if len(steps) < 3 or steps[-1] <= steps[0]:
        return True
    tenth = (steps[-1] - steps[0]) / 10
    last = lengths[steps >= steps[-1] - tenth]
    before = lengths[(steps >= steps[-1] - 2 * tenth) & (steps < steps[-1] - tenth)]
    if not len(last) or not len(before):
        return True
    return float(last.mean()) < (1 - STILL_IMPROVING) * float(before.mean())


def _final(values: np.ndarray) -> float:
    """The mean over the last tenth of a band's points: the figure a reader reads off the curve's end."""
    return float(values[-max(1, len(values) // 10):].mean())


def grouped(trials: list[Trial], figure: str) -> dict:
    """{cell: {agent: [trials]}} of the figure's trials that have a training curve, cells in the figure's
    order (an unlimited training set, "unlimited", last)."""
    cells: dict = {}
    for t in trials:
        if t.config.get("env") == FIGURES[figure]["env"] and t.train.get("episode_length"):
            cell = cell_of(t, figure)
            cells.setdefault("unlimited" if cell is None else cell, {}).setdefault(t.config["agent"], []).append(t)
    order = sorted(cells, key=lambda c: (c == "unlimited", 0 if c == "unlimited" else c))
    return {c: dict(sorted(cells[c].items())) for c in order}


# what a sweep sets per trial over its recipe: the cell, the seed and the budget
_SET_BY_THE_SWEEP = ("env", "agent", "grid", "train_levels", "total_timesteps", "seed")


def unlike_recipe(trials: list[Trial]) -> dict[str, dict[str, list]]:
    """{trial folder: {setting: [the trial's value, its recipe's now]}} for each trial that ran other
    settings than its recipe file holds today (a recipe changed after the trial ran, or the sweep
    overrode it), so that a figure never passes one recipe off as another. Paths resolve from the
    current directory, as the sweep named them; a recipe that is not there is passed over."""
    from ..research.cli import load_recipe

    found: dict[str, dict[str, list]] = {}
    for t in trials:
        path = Path(str(t.config.get("recipe") or ""))
        if not t.config.get("recipe") or not path.is_file():
            continue
        recipe = load_recipe(path)  # the one reader of a recipe's [config], which the sweep also read
        differ = {k: [t.config.get(k), v] for k, v in recipe.items() if k not in _SET_BY_THE_SWEEP and t.config.get(k) != v}
        if differ:
            found[t.path.name] = differ
    return found


def summarise(trials: list[Trial], figure: str, smooth_steps: int) -> dict:
    """The figure's numbers: per cell and agent, the seeds, their steps and each curve's end and convergence."""
    cells = grouped(trials, figure)
    mine = [t for agents in cells.values() for ts in agents.values() for t in ts]
    budgets = sorted({int(t.config.get("total_timesteps", 0)) for t in mine})
    seeds = sorted({len(ts) for agents in cells.values() for ts in agents.values()})
    summary = {"figure": figure, "title": FIGURES[figure]["title"], "env": FIGURES[figure]["env"],
               "budget": {"steps_per_trial": budgets, "seeds_per_cell": seeds,
                          "thesis": {"steps_per_trial": THESIS_STEPS, "seeds_per_cell": FIGURES[figure]["thesis_runs"]}},
               "convergence_rule": f"still improving: mean length over the last tenth of the steps more than "
                                   f"{STILL_IMPROVING:.0%} below the tenth before it",
               "cells": []}
    for cell, agents in cells.items():
        for agent, ts in agents.items():
            entry = {"cell": cell, "agent": agent,
                     "seeds": [int(t.config.get("seed", 0)) for t in ts],
                     "steps_done": [t.steps_done for t in ts],
                     "steps_budget": [int(t.config.get("total_timesteps", 0)) for t in ts],
                     "recipe": sorted({str(t.config.get("recipe")) for t in ts})}
            if differ := unlike_recipe(ts):
                entry["unlike_recipe"] = differ
            ref = reference_curve(figure, cell, agent, max(entry["steps_done"]))
            if ref is not None and ref["step"][0] <= min(entry["steps_done"]):
                # the thesis's runs at the experience ours reached, read off their curve as ours is (a window mean)
                at = min(entry["steps_done"])
                entry["thesis_train"] = {"at_steps": at, "seeds": int(ref["seeds"][0]),
                                         "length": round(float(np.interp(at, ref["step"], ref["length_mean"])), 2),
                                         "success": round(float(np.interp(at, ref["step"], ref["success_mean"])), 3)}
            for part in ("train", "heldout"):
                curves = [getattr(t, part)["episode_length"] for t in ts if getattr(t, part).get("episode_length")]
                if len(curves) < len(ts):
                    continue
                window = smooth_steps if part == "train" else 0  # held-out scores are few and already means
                steps, mean, std = band(curves, window)
                succ = band([getattr(t, part)["success"] for t in ts], window)[1]
                entry[part] = {"final_length": round(_final(mean), 2), "final_length_std": round(_final(std), 2),
                               "final_success": round(_final(succ), 3), "still_improving": still_improving(steps, mean)}
            summary["cells"].append(entry)
    return summary


def _cell_label(figure: str, cell) -> str:
    if figure == "figure-4-1":
        return f"{cell}×{cell}"
    return "unlimited levels" if cell in (None, "unlimited") else f"{cell} levels"


def draw(trials: list[Trial], figure: str, out_dir: Path, *, smooth_steps: int = SMOOTH_STEPS,
         written_by: str = "") -> tuple[Path, Path] | None:
    """Write FIGURE.png and FIGURE.json for the trials of that figure's env; None if there are none."""
    summary = summarise(trials, figure, smooth_steps)
    if not summary["cells"]:
        return None
    plt = pyplot()
    cells = grouped(trials, figure)
    # at least 8 inches wide: the two-line title (figure and budget) must fit over a single column
    fig, axes = plt.subplots(2, len(cells), figsize=(max(3.6 * len(cells), 8.0), 6), squeeze=False, sharex="col")
    for col, (cell, agents) in enumerate(cells.items()):
        for agent, ts in agents.items():
            colour = AGENT_COLOURS.get(agent)
            parts = [("train", "-", smooth_steps)] + ([("heldout", "--", 0)] if figure == "figure-4-2" else [])
            for part, style, window in parts:
                if any(not getattr(t, part).get("episode_length") for t in ts):
                    continue
                for row, metric in enumerate(("episode_length", "success")):
                    steps, mean, std = band([getattr(t, part)[metric] for t in ts], window)
                    where = "training levels" if part == "train" else "held-out levels"
                    label = f"{agent} (n={len(ts)})" if figure == "figure-4-1" else f"{agent}, {where}"
                    ax = axes[row][col]
                    ax.fill_between(steps / 1e6, mean - std, mean + std, color=colour, alpha=0.2)
                    ax.plot(steps / 1e6, mean, style, color=colour, label=label, linewidth=1.8)
            budget = max(int(t.config.get("total_timesteps", 0)) for t in ts)
            ref = reference_curve(figure, cell, agent, budget)
            if ref is not None:
                for row, metric in enumerate(("length_mean", "success_mean")):
                    axes[row][col].plot(ref["step"] / 1e6, ref[metric], ":", color=AGENT_COLOURS.get(agent), linewidth=1.4,
                                        alpha=0.8, label=f"thesis {agent} (n={int(ref['seeds'][0])})"
                                        + (", training levels" if figure == "figure-4-2" else ""))
        axes[0][col].set_title(_cell_label(figure, cell))
        drawn = ("train", "heldout") if figure == "figure-4-2" else ("train",)
        flagged = [f"{c['agent']}{' held-out' if part == 'heldout' else ''}" for c in summary["cells"] if c["cell"] == cell
                   for part in drawn if c.get(part, {}).get("still_improving")]
        if flagged:
            axes[0][col].text(0.98, 0.98, "still improving:\n" + ", ".join(flagged), transform=axes[0][col].transAxes,
                              ha="right", va="top", fontsize=7, color="dimgray")
        axes[1][col].set_xlabel("environment steps (millions)")
        axes[1][col].set_ylim(-0.02, 1.02)
        for row in range(2):
            axes[row][col].grid(alpha=0.3)
    axes[0][0].set_ylabel("average episode length")
    axes[1][0].set_ylabel("success rate")
    for ax in axes[0]:
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{FIGURES[figure]['title']}, mean ± std over seeds\nbudget: {budget_text(summary)}", fontsize=9)
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    png, meta = out_dir / f"{figure}.png", out_dir / f"{figure}.json"
    fig.savefig(png, dpi=80, metadata=png_metadata(png, generated_by(written_by)))
    plt.close(fig)
    meta.write_text(json.dumps({"generated_by": generated_by(written_by), **summary}, indent=2) + "\n")
    return png, meta


def budget_text(summary: dict) -> str:
    """"3M steps per trial × 1 seed(s) per cell (the thesis: 25M × 4)", from a figure's JSON."""
    budget = summary["budget"]
    steps = "/".join(f"{s / 1e6:.3g}M" for s in budget["steps_per_trial"])
    seeds = "/".join(map(str, budget["seeds_per_cell"]))
    return (f"{steps} steps per trial × {seeds} seed(s) per cell "
            f"(the thesis: {budget['thesis']['steps_per_trial'] / 1e6:g}M × {budget['thesis']['seeds_per_cell']})")


def caption(summary: dict) -> str:
    """One line for a figure's reader: what it shows, its budget beside the thesis's, and what had not converged."""
    text = f"{summary['title']}: {budget_text(summary)}"
    unfinished = [f"{c['cell']} {c['agent']}" for c in summary["cells"]
                  if any(done < goal for done, goal in zip(c["steps_done"], c["steps_budget"]))]
    improving = [f"{c['cell']} {c['agent']}" for c in summary["cells"] if c.get("train", {}).get("still_improving")]
    if unfinished:
        text += f"; still training: {', '.join(unfinished)}"
    if improving:
        text += f"; still improving at the end (not converged): {', '.join(improving)}"
    stale = [f"{c['cell']} {c['agent']}" for c in summary["cells"] if c.get("unlike_recipe")]
    if stale:
        settings = sorted({k for c in summary["cells"] for d in c.get("unlike_recipe", {}).values() for k in d})
        text += f"; ran with other {', '.join(settings)} than its recipe holds now: {', '.join(stale)}"
    return text


def plot_sweeps(sweep_dirs: list[Path], out_dir: Path, *, smooth_steps: int = SMOOTH_STEPS) -> list[Path]:
    """Both figures from whichever sweeps are given; a figure without trials is skipped."""
    trials = find_trials(sweep_dirs)
    written_by = shlex.join(["vsearch", "experiment", "plot", *map(str, sweep_dirs), "--out", str(out_dir)])
    written = []
    for figure in FIGURES:
        files = draw(trials, figure, out_dir, smooth_steps=smooth_steps, written_by=written_by)
        if files:
            written += list(files)
    if not written:
        raise SpecError("none of these trials has a finished training episode yet; train them further first")
    return written
