"""The training campaign behind the shipped policies: status, curves beside the reference run, shipping.

A campaign run is a training run directory (see `scripts/campaign.sh`), trained in pieces
that each resume exactly where the last one stopped. Checkpoints are chosen on the
validation levels (`best.pt`, written by the trainer); the test levels are touched only
when a policy ships, to measure the row that stands for it.
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..agents.policy import SHIPPED_DIR
from ..envs.specs import NUM_TEST_LEVELS, NUM_TEST_RUNS, SpecError, make_spec
from ..experiments.curves import csv_rows, smoothed
from ..extras import pyplot
from ..generated import generated_by, markdown_header, png_metadata
from ..thesis import shipped_table, thesis_row

REFERENCE_CURVES = Path(__file__).with_name("reference_curves.csv")
# the learned agents' rows of Table 4.1, in the order every table of shipped policies lists them
AGENT_ROWS = (("gaussian", "temporal"), ("gaussian", "spatial"), ("terrain", "temporal"), ("terrain", "spatial"),
              ("camera", "temporal"), ("camera", "spatial"))


def thesis_text(env: str, agent: str) -> dict[str, str]:
    """The thesis's row as text, mean±std; its length in steps, the printed length − 1 (docs/RULES.md §4.1)."""
    row = thesis_row(env, agent)
    return {m: f"{row[m]['mean']:.2f}±{row[m]['std']:.2f}" for m in ("spl", "success", "length")}


# which measured baseline each agent must beat on length (the shipped policies' bars), and the success it needs
BAR_BASELINE = {
    ("gaussian", "spatial"): ("exhaustive", 0.98), ("terrain", "spatial"): ("exhaustive", 0.98),
    ("camera", "temporal"): ("exhaustive", 0.98), ("camera", "spatial"): ("exhaustive", 0.98),
    ("gaussian", "temporal"): ("greedy", 0.95), ("terrain", "temporal"): ("greedy", 0.95),
}


def bar_merit(score: dict[str, float], need_success: float) -> tuple[bool, float]:
    """The bar's order for weights, higher first (docs/RULES.md §4.5): those with the bar's success
    before those without; among the first the shorter mean length, among the second the higher SPL.
    Both `campaign ship --by length` and `campaign seeds` choose by it."""
    length = score["length"]
    ok = score["success"] >= need_success and length is not None and not math.isnan(length)
    return (True, -length) if ok else (False, score["spl"])


def _float(value: str | None) -> float:
    try:
        return float(value) if value not in (None, "") else math.nan
    except ValueError:
        return math.nan


def reference_curve(env: str, agent: str) -> dict[str, np.ndarray]:
    """The thesis authors' training curve (Table 4.1 runs): mean, min and max over their seeds."""
    rows = [r for r in csv_rows(REFERENCE_CURVES) if r["env"] == env and r["agent"] == agent]
    return {k: np.array([float(r[k]) for r in rows]) for k in ("step", "length_mean", "length_min", "length_max", "success_mean")}


def bar_for(env: str, agent: str) -> tuple[str, float | None, float]:
    """(baseline name, its measured length on the test levels or None, the success needed)."""
    baseline, success = BAR_BASELINE[(env, agent)]
    table = shipped_table() or {"rows": []}
    for row in table["rows"]:
        if row["env"] == env and row["agent"] == baseline:
            return baseline, row["length"]["ours"]["mean"], success
    return baseline, None, success


@dataclass
class RunStatus:
    run_dir: Path
    env: str
    agent: str
    seed: int
    global_step: int
    wall_hours: float
    train_length: float  # mean of the last 50 iterations' finished episodes, failures at max_steps
    validation: dict[str, float]  # the latest validation row
    best: dict[str, float]  # the validation row of best.pt
    reference_length: float | None = None
    """The reference run's training length (mean of its seeds) averaged over the same steps of
    experience as `train_length` (a warm start's counted from the start of its chain)."""
    cell: tuple[str, int] | None = None
    """The Fig. 4.1/4.2 cell of a sweep trial that is not Table 4.1's setting (`figure_cell`): it has no
    Table 4.1 bar, and its reference is the thesis's run of that cell."""
    steps_before: int | None = 0
    """Env steps behind a warm start (`--init-from`), every run of its chain counted; None where the
    start's checkpoint is not there to read them from."""
    hours_left: float | None = None
    """Training hours to the run's step budget at the rate of its last 50 iterations (validation
    included); None without a budget or a measurable rate."""

    def as_dict(self) -> dict:
        return {k: (str(v) if isinstance(v, Path) else v) for k, v in self.__dict__.items()}


def figure_cell(config: dict) -> tuple[str, int] | None:
    """("figure-4-1", grid side) or ("figure-4-2", training levels) for a run trained on another setting
    than Table 4.1's (a gaussian grid other than the env's own, a limited training set); None for a run
    on Table 4.1's. Such a run is a sweep trial: it cannot stand for a Table 4.1 row."""
    if config.get("train_levels"):
        return ("figure-4-2", int(config["train_levels"]))
    grid = config.get("grid")
    if grid is not None and make_spec(config["env"], grid).grid != make_spec(config["env"]).grid:
        return ("figure-4-1", int(grid[0] if isinstance(grid, list) else grid))
    return None


def run_status(run_dir: str | Path) -> RunStatus:
    run = Path(run_dir)
    config_path = run / "config.json"
    if not config_path.is_file():
        raise SpecError(f"{run} has no config.json; is it a training run directory?")
    config = json.loads(config_path.read_text())
    progress = csv_rows(run / "progress.csv")
    validation = csv_rows(run / "validation.csv")
    recent = [r for r in progress[-50:] if not math.isnan(_float(r["episode_length"]))]
    lengths = [_float(r["episode_length"]) for r in recent]
    best = max(validation, key=lambda r: _float(r["sampled_spl"]), default={})
    before = steps_behind(config.get("init_from"))
    cell = figure_cell(config)
    return RunStatus(
        run_dir=run, env=config["env"], agent=config["agent"], seed=int(config["seed"]),
        global_step=int(progress[-1]["global_step"]) if progress else 0,
        wall_hours=_float(progress[-1]["wall_s"]) / 3600 if progress else 0.0,
        train_length=float(np.mean(lengths)) if lengths else math.nan,
        validation={k: _float(v) for k, v in (validation[-1] if validation else {}).items()},
        best={k: _float(v) for k, v in best.items()},
        reference_length=None if before is None or not recent else reference_length_over(
            config["env"], config["agent"], [before + _float(r["global_step"]) for r in recent], cell),
        cell=cell,
        steps_before=before,
        hours_left=hours_to_budget(progress[-50:], config.get("total_timesteps")),
    )


def steps_behind(init_from: str | None) -> int | None:
    """The env steps a run's start stands on: 0 from scratch, the sum over its warm-start chain,
    or None where the chain cannot be read (its first checkpoint is gone)."""
    if not init_from:
        return 0
    chain = warm_start_chain(init_from)
    return sum(link["env_steps"] for link in chain) if chain else None


def hours_to_budget(rows: list[dict[str, str]], total_steps: int | None) -> float | None:
    """Hours of training left to `total_steps`, at the steps per wall-second over `rows` (progress.csv's
    wall_s runs on across resumes, so a resume inside the window does not skew it)."""
    if not total_steps or len(rows) < 2:
        return None
    steps = _float(rows[-1]["global_step"]) - _float(rows[0]["global_step"])
    seconds = _float(rows[-1]["wall_s"]) - _float(rows[0]["wall_s"])
    if not steps > 0 or not seconds > 0:
        return None
    return max(0.0, total_steps - _float(rows[-1]["global_step"])) / (steps / seconds) / 3600


def cell_reference(env: str, agent: str, cell: tuple[str, int] | None) -> dict[str, np.ndarray]:
    """The thesis's runs of a Fig. 4.1/4.2 cell in `reference_curve`'s form (min and max: mean ∓ std over
    their seeds); empty where they have none (another env than the figure's). No cell: the Table 4.1 run."""
    if cell is None:
        return reference_curve(env, agent)
    from ..experiments.thesis_sweeps import FIGURES, REFERENCE_STEPS_END
    from ..experiments.thesis_sweeps import reference_curve as cell_curve

    ref = cell_curve(cell[0], cell[1], agent, REFERENCE_STEPS_END) if FIGURES[cell[0]]["env"] == env else None
    if ref is None:
        return {k: np.array([]) for k in ("step", "length_mean", "length_min", "length_max", "success_mean")}
    return {"step": ref["step"], "length_mean": ref["length_mean"], "length_min": ref["length_mean"] - ref["length_std"],
            "length_max": ref["length_mean"] + ref["length_std"], "success_mean": ref["success_mean"]}


def reference_length_over(env: str, agent: str, steps: list[float], cell: tuple[str, int] | None = None) -> float | None:
    """The reference run's mean training length at each of `steps` (linear between its points), averaged;
    None where the reference has no curve or a step lies outside it. A sweep trial's `cell` is set
    beside the thesis's runs of that cell (Figs 4.1, 4.2), not beside its Table 4.1 run."""
    ref = cell_reference(env, agent, cell)
    if not ref["step"].size or min(steps) < ref["step"][0] or max(steps) > ref["step"][-1]:
        return None
    return float(np.mean(np.interp(steps, ref["step"], ref["length_mean"])))


def _cell_text(cell: tuple[str, int]) -> str:
    return f"{cell[1]}×{cell[1]} grid" if cell[0] == "figure-4-1" else f"{cell[1]:,} training levels"


def bar_text(status: RunStatus) -> str:
    """The bar a run is trained toward, as `vsearch campaign status` prints it; a sweep trial's cell instead."""
    if status.cell is not None:
        return f"none: a cell of {status.cell[0]} ({_cell_text(status.cell)})"
    baseline, bar, success = bar_for(status.env, status.agent)
    return f"length < {baseline} {bar:.1f}, success >= {success}" if bar is not None else f"beat {baseline}"


@dataclass
class Segment:
    """One run's part of a policy's history: its rows, placed after the steps behind its start."""
    name: str
    offset: int
    progress: list[dict[str, str]]
    validation: list[dict[str, str]]


def history(run_dir: Path, init_from: str | None) -> list[Segment]:
    """The run and each run of its warm-start chain, oldest first, each cut at the step its
    successor started from; a link whose log is gone has no rows (its steps still count)."""
    chain = warm_start_chain(init_from)
    segments, offset = [], 0
    for link in reversed(chain):
        folder = Path(link["from"]).parent.parent / link["run"]
        progress, validation = (
            [r for r in csv_rows(folder / name) if int(r["global_step"]) <= link["env_steps"]]
            for name in ("progress.csv", "validation.csv"))
        segments.append(Segment(link["run"], offset, progress, validation))
        offset += link["env_steps"]
    if init_from and not chain:
        return []  # the start cannot be read: its steps are unknown, so the run cannot be placed
    return segments + [Segment(run_dir.name, offset, csv_rows(run_dir / "progress.csv"), csv_rows(run_dir / "validation.csv"))]


def plot_run(run_dir: str | Path, out: str | Path, *, shipped_step: int | None = None) -> Path:
    """Two panels: episode length and success against env steps, beside the reference run.

    A warm-started run is drawn after every run of its chain, each at its own steps of
    experience, so the whole policy's history stands beside the reference at the same points.
    The training curve counts failures at the step limit, as the reference's does; the
    validation points (sampled and argmax play) are Table-4.1 lengths over successes.
    `shipped_step` (the run's own step of the shipped weights) draws a line where they came from.
    """
    plt = pyplot()

    status = run_status(run_dir)
    run = Path(run_dir)
    config = json.loads((run / "config.json").read_text())
    # a start that cannot be read: the run alone, from 0 (its own counter)
    segments = history(run, config.get("init_from")) or [
        Segment(run.name, 0, csv_rows(run / "progress.csv"), csv_rows(run / "validation.csv"))]
    offset = segments[-1].offset
    ref = cell_reference(status.env, status.agent, status.cell)
    fig, (ax_len, ax_ok) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for ax, key, ref_key in ((ax_len, "episode_length", "length_mean"), (ax_ok, "success", "success_mean")):
        if ref["step"].size:
            ax.plot(ref["step"] / 1e6, ref[ref_key], color="tab:gray",
                    label="reference run (mean of seeds)" if status.cell is None else
                    f"the thesis's runs of this cell ({_cell_text(status.cell)}; mean ± std of seeds)")
            if key == "episode_length":
                ax.fill_between(ref["step"] / 1e6, ref["length_min"], ref["length_max"], color="tab:gray", alpha=0.2)
    for i, seg in enumerate(segments):
        first = i == 0  # label each kind of line once
        steps = seg.offset + np.array([_float(r["global_step"]) for r in seg.progress])
        for ax, key in ((ax_len, "episode_length"), (ax_ok, "success")):
            values = np.array([_float(r[key]) for r in seg.progress])
            ok = ~np.isnan(values)
            # a start's first iterations finish only its shortest episodes: draw the trailing mean
            # once it spans 10 iterations (or the whole of a shorter run)
            settle = min(10, int(ok.sum())) - 1
            if ok.any():
                ax.plot(steps[ok][settle:] / 1e6, smoothed(values[ok], 50)[settle:], color="tab:blue",
                        label="vsearch, training" if first else None)
            if seg.offset:
                ax.axvline(seg.offset / 1e6, color="tab:gray", ls="-", lw=0.5)
        if seg.offset and len(segments) > 1:
            ax_len.annotate(seg.name.rsplit("_", 1)[-1], (seg.offset / 1e6, 1), xycoords=("data", "axes fraction"),
                            xytext=(2, -10), textcoords="offset points", fontsize=6, color="tab:gray")
        if seg.validation:
            vsteps = (seg.offset + np.array([_float(r["global_step"]) for r in seg.validation])) / 1e6
            for mode, color in (("sampled", "tab:orange"), ("argmax", "tab:green")):
                ax_len.plot(vsteps, [_float(r[f"{mode}_length"]) for r in seg.validation], "o-", ms=3, color=color,
                            label=f"validation, {mode} (over successes)" if first else None)
                ax_ok.plot(vsteps, [_float(r[f"{mode}_success"]) for r in seg.validation], "o-", ms=3, color=color,
                           label=f"validation, {mode}" if first else None)
    if shipped_step is not None:
        for ax in (ax_len, ax_ok):
            ax.axvline((offset + shipped_step) / 1e6, color="tab:purple", ls=":", lw=1,
                       label=f"shipped weights ({(offset + shipped_step) / 1e6:.2f}M)")
    baseline, bar, _ = bar_for(status.env, status.agent)
    if bar is not None and status.cell is None:  # a sweep trial's setting has no Table 4.1 bar
        ax_len.axhline(bar, color="tab:red", ls="--", lw=1, label=f"{baseline} (vsearch, test) {bar:.1f}")
    where = status.env if status.cell is None else f"{status.env} ({_cell_text(status.cell)})"
    title = f"{where} {status.agent} s{status.seed}: {status.global_step / 1e6:.2f}M steps, {status.wall_hours:.1f} h"
    if offset:  # and with its warm start: each earlier segment's log ends where its successor started
        before = ", ".join(seg.name.rsplit("_", 1)[-1] for seg in segments[:-1])
        known = all(seg.progress for seg in segments)  # a partial sum would pass for the whole
        wall = f", {sum(_float(seg.progress[-1]['wall_s']) for seg in segments) / 3600:.1f} h" if known else ""
        title += f"; {(offset + status.global_step) / 1e6:.2f}M{wall} with {before}"
    ax_len.set(xlabel="env steps (M)", ylabel="episode length (steps)", yscale="log", title=title)
    ax_len.title.set_fontsize(9)
    ax_ok.set(xlabel="env steps (M)", ylabel="success rate", ylim=(0, 1.02), title="success")
    limit = max((offset + status.global_step) / 1e6 * 1.5, 1.0)
    for ax in (ax_len, ax_ok):
        ax.set_xlim(0, limit)
        ax.grid(alpha=0.3)
    ax_len.legend(fontsize=7)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, metadata=png_metadata(out, generated_by(f"vsearch campaign plot {run} --out {out}")))
    plt.close(fig)
    return out


def validation_score(spec, path: Path, levels: Sequence[int]) -> dict[str, float]:
    """Sampled play of a checkpoint on validation levels, one run: mean SPL, success and length."""
    from ..agents.policy import load_policy
    from ..evaluation import evaluate

    summary = evaluate(spec, load_policy(str(path), spec), levels=levels, runs=1).summary()
    return {k: summary[k]["mean"] for k in ("spl", "success", "length")}


def ship(run_dir: str | Path, *, shipped_dir: Path = SHIPPED_DIR, **kwargs) -> dict:
    """Ship a run's chosen weights (see `_ship`), one ship per policy at a time.

    Two ships of the same policy (two seeds, one per core) then run one after the other,
    and the second is compared against the weights the first shipped; ships of different
    policies run side by side.
    """
    status = run_status(run_dir)
    with _exclusive(shipped_dir, f"{status.env}_{status.agent}"):
        return _ship(status, shipped_dir=shipped_dir, **kwargs)


def _ship(status: RunStatus, *, shipped_dir: Path = SHIPPED_DIR, force: bool = False, episodes: int = NUM_TEST_LEVELS,
          runs: int = NUM_TEST_RUNS, progress=None, table_json: Path | None = None,
          candidates: Sequence[str] = (), validation_episodes: int | None = None, by: str = "spl",
          scored: dict[str, dict[str, float]] | None = None, on_test_played=None) -> dict:
    """Ship a run's best.pt as shipped/ENV_AGENT.pt if it beats the shipped file on the validation levels.

    `by` is what "beats" means: "spl" (the thesis's measure, and what picks best.pt during
    training) or "length" (the bar's: the shortest mean length among weights that reach the
    bar's success, see BAR_BASELINE); "length" needs `candidates`.

    `candidates` (files of the run, e.g. best.pt and checkpoint.pt) are scored afresh on
    `validation_episodes` validation levels and the best of them stands instead: more
    levels than training's checks pick with less luck. The test levels are never used to choose.
    `scored` gives candidates' scores already measured on those same levels (`campaign seeds`
    has just played them), which are then not played again.
    Then measure the chosen weights on the test levels (sampled play, `runs` runs, and argmax
    play) and record metrics.json, the curve figure and the README table, and, given
    `table_json` (a saved Table 4.1), its row there. Returns its metrics entry.
    `on_test_played` is given the sampled test play (an `Evaluation`) once it ends.
    """
    from ..agents.checkpoint import export_policy, load_checkpoint
    from ..agents.policy import load_policy
    from ..envs.specs import validation_levels
    from ..evaluation import evaluate

    run = status.run_dir
    config = json.loads((run / "config.json").read_text())
    if status.agent == "spatial" and config.get("read_position", True):
        # shipped/ holds the rows that stand for the thesis's agents, and the position plane is
        # our addition to its read (docs/RULES.md §6), like the other off-thesis options
        raise SpecError(f"{run} reads its map with the position plane (read_position true), which the thesis's "
                        f"spatial agent does not: it cannot ship as that row. Score it with "
                        f"vsearch evaluate --agent {run}/best.pt --split validation instead")
    if status.cell is not None:
        raise SpecError(f"{run} trained a cell of {status.cell[0]} ({_cell_text(status.cell)}), not Table 4.1's "
                        f"{status.env}: it cannot ship as that row. Score it with "
                        f"vsearch evaluate --agent {run}/best.pt --split validation instead")
    spec = make_spec(status.env)
    name = f"{status.env}_{status.agent}"
    target = shipped_dir / f"{name}.pt"
    val_levels = validation_levels(validation_episodes or int(config.get("validation_episodes", 100)))
    levels_text = f"validation levels {val_levels[0]}..{val_levels[-1]}"

    need_success = BAR_BASELINE[(status.env, status.agent)][1]

    def merit(score: dict[str, float]) -> tuple[bool, float]:
        """Higher is better: by length, the bar's order (`bar_merit`); by SPL, the thesis's measure."""
        return (True, score["spl"]) if by == "spl" else bar_merit(score, need_success)

    def describe(score: dict[str, float]) -> str:
        if by == "spl":
            return f"SPL {score['spl']:.3f}"
        return f"length {score['length']:.1f} at success {score['success']:.3f}"

    scores: dict[str, dict[str, float]] = {}
    if candidates:
        paths = [run / c for c in candidates]
        bad = [c for c, p in zip(candidates, paths) if not p.is_file() or p.parent.resolve() != run.resolve()]
        if bad:
            raise SpecError(f"--candidates takes names of files in {run}, e.g. best.pt checkpoint.pt; "
                            f"not {', '.join(bad)}")
        scores = {p.name: (scored or {}).get(p.name) or validation_score(spec, p, val_levels) for p in paths}
        chosen = run / max(scores, key=lambda name: merit(scores[name]))
        chosen_score = scores[chosen.name]
        chosen_on = (f"{levels_text}, sampled {describe(chosen_score)} ({chosen.name}, best of "
                     + ", ".join(f"{k} {describe(v)}" for k, v in scores.items()) + ")")
    elif by != "spl":
        raise SpecError(f"choosing by {by} scores files afresh on the validation levels: name them with "
                        f"--candidates (e.g. best.pt checkpoint.pt); best.pt alone was chosen by SPL")
    else:
        chosen = run / "best.pt"
        if not chosen.is_file() or not status.best:
            raise SpecError(f"{run} has no best.pt yet: train with --validate-every N first")
        chosen_score = {"spl": status.best["sampled_spl"], "success": status.best["sampled_success"],
                        "length": status.best["sampled_length"]}
        chosen_on = f"{levels_text}, sampled {describe(chosen_score)}"
    extra = {"chosen_by": by, **({"validation_candidates": scores} if scores else {})}
    if not merit(chosen_score)[0]:
        return {"shipped": False, "reason": f"no candidate reaches success {need_success} on {levels_text}: "
                f"{chosen.name} has sampled {describe(chosen_score)}", **extra}
    if target.is_file() and not force:
        current = validation_score(spec, target, val_levels)
        if merit(current) >= merit(chosen_score):
            return {"shipped": False, "reason": f"the shipped {name} scores validation {describe(current)}, "
                    f"{chosen.name} {describe(chosen_score)}", **extra}
    export_policy(chosen, target)
    ckpt = load_checkpoint(target)
    test_play = evaluate(spec, load_policy(str(target), spec), episodes=episodes, runs=runs, on_episode_done=progress)
    if on_test_played:  # the caller pairs these episodes with a baseline's instead of replaying them
        on_test_played(test_play)
    sampled = test_play.summary(level_uncertainty=True)  # Table 4.1 shows the SE over levels
    argmax = evaluate(spec, load_policy(str(target), spec, deterministic=True), episodes=episodes, runs=1).summary()
    step_rows = [r for r in csv_rows(run / "progress.csv") if int(r["global_step"]) <= ckpt["global_step"]]
    # a warm-started run (--init-from) counts from 0: the policy's experience includes its start's
    init = config.get("init_from")
    chain = warm_start_chain(init)
    before = sum(link["env_steps"] for link in chain)
    # wall time, like env steps, counts every run behind the policy; None if one's log is missing
    own_wall = _float(step_rows[-1]["wall_s"]) if step_rows else math.nan
    wall_before = wall_seconds_before(chain) if before else 0.0
    entry = {
        "file": target.name, "env": status.env, "agent": status.agent, "seed": status.seed,
        "run": f"campaign/{run.name}",
        "env_steps": before + int(ckpt["global_step"]),
        **({"warm_start": {"from": init, "env_steps_before": before, "wall_seconds_before": wall_before,
                           "chain": chain}} if before else {}),
        "wall_seconds": None if wall_before is None or math.isnan(own_wall) else round(own_wall + wall_before, 1),
        "trained_steps_so_far": status.global_step,
        "chosen_on": chosen_on,
        **extra,
        "hyper_parameters": {k: config.get(k) for k in (
            "num_envs", "num_steps", "num_minibatches", "update_epochs", "gamma", "learning_rate", "anneal_lr", "ent_coef",
            "bf16", "scene_reuse", "map_channels", "read_position")},
        "test": {k: sampled[k] for k in ("episodes", "runs", "spl", "success", "length")},
        "test_argmax": {k: argmax[k] for k in ("episodes", "runs", "spl", "success", "length")},
        "thesis": thesis_text(status.env, status.agent),
    }
    plot_run(run, shipped_dir / f"curves_{name}.png", shipped_step=int(ckpt["global_step"]))
    # two runs shipped at once (one per core) share these files: read-modify-write them in turn
    with _exclusive(shipped_dir):
        metrics_path = shipped_dir / "metrics.json"
        metrics = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
        metrics = {"generated_by": SHIPPED_BY, **{k: v for k, v in metrics.items() if k != "generated_by"}}
        metrics[name] = entry
        metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
        write_readme_table(shipped_dir, metrics)
        if table_json is not None:
            from ..experiments.table import record_row

            record_row(sampled, status.env, status.agent, _table_note(entry), table_json)
    return {"shipped": True, **entry}


# metrics.json and the README's table gather one `vsearch campaign ship` per policy
SHIPPED_BY = '`vsearch campaign ship RUN_DIR`, once per policy (each entry\'s "run" is its RUN_DIR)'


ARCHIVE_NAME = "archive.json"
ARCHIVED_FILES = ("checkpoint.pt", "init.pt", "best.pt", "agent.pt")
# what an archive entry keeps of a checkpoint's config: enough to follow a warm-start chain
_ARCHIVED_CONFIG = ("env", "agent", "seed", "init_from", "total_timesteps", "recipe")


def _link_facts(init: str) -> tuple[dict, int] | None:
    """(config, global_step) of a warm start's checkpoint: read from the file, or from its run's
    archive.json once `vsearch campaign archive` has taken the file out of the tree."""
    path = Path(init)
    if path.is_file():
        return _start_facts(str(path.resolve()), path.stat().st_mtime_ns)
    entry = read_archive(path.parent).get(path.name)
    return (entry["config"], int(entry["global_step"])) if entry else None


def read_archive(run_dir: Path) -> dict[str, dict]:
    path = Path(run_dir) / ARCHIVE_NAME
    return json.loads(path.read_text())["files"] if path.is_file() else {}


def restore_run(run_dir: str | Path, names: Sequence[str] = ("checkpoint.pt",), *, show) -> list[str]:
    """Bring a run's archived files back into the tree, byte for byte, so that it trains on (a run
    paused between pieces is archived too: its state lives in the history, not in every clone).

    `show(commit, path)` returns the file's bytes at that commit (`git show COMMIT:PATH`); each is
    checked against the SHA-256 archive.json recorded before it is written. A file already in the
    tree is left as it is. Returns the names restored."""
    run = Path(run_dir)
    entries = read_archive(run)
    restored = []
    for name in names:
        path = run / name
        if path.is_file():
            continue
        entry = entries.get(name)
        if entry is None:
            raise SpecError(f"{path} is not in the tree and {run / ARCHIVE_NAME} does not list it; nothing to restore")
        data = show(entry["commit"], path.as_posix())
        if hashlib.sha256(data).hexdigest() != entry["sha256"]:
            raise SpecError(f"{path} at commit {entry['commit']} is not the archived version (SHA-256 differs); "
                            "nothing was written")
        tmp = path.with_name(path.name + ".restoring")
        tmp.write_bytes(data)
        tmp.replace(path)
        restored.append(name)
    return restored


def archive_run(run_dir: str | Path, *, keep: Sequence[str] = (), commit_of=None) -> dict[str, dict]:
    """Take a run's checkpoints out of the working tree, keeping what the tools need.

    A run that no longer trains (or pauses between pieces: `restore_run` brings it back) keeps its config and CSVs; each checkpoint file it drops is
    recorded in the run's archive.json (written by `vsearch campaign archive`) with its step,
    the config facts a warm-start chain follows, its size and SHA-256, and the commit that holds
    it, from which `git show COMMIT:PATH > PATH` restores it byte for byte. `commit_of(path)`
    names that commit (the last one that touched the file; it must hold this very version).

    A finished run (its agent.pt, which training writes only at its budget, is there) resumes
    nothing: its checkpoint.pt is deleted, not archived, so it need never be committed, and an
    entry of an earlier one (a pause between pieces) is dropped, since restoring it would resume
    a mid-training state over the finished run's CSVs.
    """
    from ..agents.checkpoint import load_checkpoint

    run = Path(run_dir)
    if not (run / "config.json").is_file():
        raise SpecError(f"{run} has no config.json; is it a training run directory?")
    entries = read_archive(run)
    drop_checkpoint = ((run / "agent.pt").is_file() or "agent.pt" in entries) and "checkpoint.pt" not in keep
    for name in ARCHIVED_FILES:
        path = run / name
        if name in keep or not path.is_file() or (name == "checkpoint.pt" and drop_checkpoint):
            continue
        data = path.read_bytes()
        commit = commit_of(path) if commit_of else None
        if not commit:
            raise SpecError(f"{path} is not committed as it is now: commit it first, so that the archive can point at it")
        ckpt = load_checkpoint(path)
        config = ckpt.get("config") or {}
        entries[name] = {"global_step": int(ckpt.get("global_step", 0)),
                         "config": {k: config.get(k) for k in _ARCHIVED_CONFIG if k in config},
                         "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "commit": commit,
                         "restore": f"git show {commit}:{path.as_posix()} > {path.as_posix()}"}
    if drop_checkpoint:  # only once every file to archive has its commit: a refusal removes nothing
        entries.pop("checkpoint.pt", None)
        (run / "checkpoint.pt").unlink(missing_ok=True)
    body = {"written_by": "vsearch campaign archive (vsearch_core/research/campaign.py, archive_run)",
            "files": dict(sorted(entries.items()))}
    (run / ARCHIVE_NAME).write_text(json.dumps(body, indent=1) + "\n")
    for name in entries:
        if name not in keep and (run / name).is_file():
            (run / name).unlink()
    return entries


def warm_start_chain(init: str | None, max_links: int = 16) -> list[dict]:
    """The runs a warm start stands on, nearest first: [{"from", "run", "env_steps"}, ...].

    Each checkpoint's config names its own `init_from`, so a start taken from a warm-started
    run (e.g. a frozen copy of its checkpoint) still counts all the experience behind it.
    An archived checkpoint is read from its run's archive.json. A missing file ends the
    chain; so does a loop.
    """
    chain: list[dict] = []
    seen: set[str] = set()
    while init and len(chain) < max_links:
        facts = _link_facts(init)
        key = str(Path(init).resolve())
        if facts is None or key in seen:
            break
        seen.add(key)
        cfg, steps = facts
        run = f"{cfg.get('env')}_{cfg.get('agent')}_s{cfg.get('seed')}" if cfg else Path(init).parent.name
        chain.append({"from": str(init), "run": run, "env_steps": steps,
                      "wall_seconds": wall_seconds_at(Path(init).parent.parent / run, steps)})
        init = cfg.get("init_from")
    return chain


@lru_cache(maxsize=256)
def _start_facts(path: str, mtime_ns: int) -> tuple[dict, int]:
    """(config, global_step) of a checkpoint, read once per version of the file: runs of one
    campaign share the links of their chains."""
    from ..agents.checkpoint import load_checkpoint

    ckpt = load_checkpoint(path)
    return ckpt.get("config") or {}, int(ckpt.get("global_step", 0))


def wall_seconds_at(run_dir: Path, step: int) -> float | None:
    """The run's training wall time when it reached `step` (its progress.csv; the last row at or before
    the step), or None where the run's log is not there."""
    rows = [r for r in csv_rows(run_dir / "progress.csv") if int(r["global_step"]) <= step]
    wall = _float(rows[-1]["wall_s"]) if rows else math.nan
    return None if math.isnan(wall) else round(wall, 1)


def wall_seconds_before(chain: list[dict]) -> float | None:
    """The wall time behind a warm start, every link of its chain counted; None if a link's is unknown."""
    walls = [link.get("wall_seconds") for link in chain]
    return None if any(w is None for w in walls) else round(sum(walls), 1)


@contextmanager
def _exclusive(shipped_dir: Path, name: str = "shared-files"):
    """An advisory lock keyed by the shipped folder and `name` (a policy, or the files all ships share).

    POSIX only; elsewhere there is none.
    """
    try:
        import fcntl
    except ImportError:  # Windows: shipping one run at a time is the user's to ensure
        yield
        return
    key = hashlib.sha1(str(shipped_dir.resolve()).encode()).hexdigest()[:12]
    with open(Path(tempfile.gettempdir()) / f"vsearch-ship-{key}-{name}.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _table_note(entry: dict) -> str:
    """Where a Table 4.1 agent row comes from, e.g. 'campaign policy campaign/x_s1 at 6,422,528 env steps, ...'."""
    warm = entry.get("warm_start")
    if warm:
        own = entry["env_steps"] - warm["env_steps_before"]
        chain = warm.get("chain") or [{"from": warm["from"], "run": Path(warm["from"]).parent.name,
                                       "env_steps": warm["env_steps_before"]}]
        links = ", itself warm-started from ".join(
            f"{link['run']}'s best at {link['env_steps']:,}" if Path(link["from"]).stem == "best"
            else f"{link['run']} at {link['env_steps']:,} of its own steps" for link in chain)
        steps = f"(warm-started from {links}) at {own:,} of its own env steps ({entry['env_steps']:,} in all)"
    else:
        steps = f"at {entry['env_steps']:,} env steps"
    return f"campaign policy {entry['run']} {steps}, chosen on validation levels; measured by vsearch campaign ship"


def _fmt(stat: dict, digits: int) -> str:
    return "n/a" if stat["mean"] is None else f"{stat['mean']:.{digits}f}±{stat['std']:.{digits}f}"


def _seed_rows(metrics: dict) -> list[str]:
    """Each seed's own figures, for the rows shipped over their training seeds (`vsearch campaign seeds --ship`)."""
    rows, episodes = [], set()
    for env, agent in AGENT_ROWS:
        row = (metrics.get(f"{env}_{agent}") or {}).get("seeds")
        if not row:
            continue
        episodes.add(row["validation_episodes"])
        for s in row["seeds"]:
            v, t = s["validation"], s["test"]
            length = "n/a" if v["length"] is None else f"{v['length']:.1f}"
            mark = " (ships)" if s["seed"] == row["ships"]["seed"] else ""
            steps = s["candidates"][s["file"]]["env_steps"]
            rows.append(f"| {env}_{agent} | s{s['seed']}{mark} | {s['file']} at {steps:,} | {length} ({v['success']:.3f}) | "
                        f"{_fmt(t['spl'], 2)} | {_fmt(t['success'], 2)} | {_fmt(t['length'], 1)} |")
        t = row["test"]
        rows.append(f"| {env}_{agent} | mean ± std over {len(row['seeds'])} seeds | | | {_fmt(t['spl'], 2)} | "
                    f"{_fmt(t['success'], 2)} | {_fmt(t['length'], 1)} |")
    if not rows:
        return []
    return ["", f"Rows shipped over their training seeds: each seed's figures (sampled play on "
            f"{'/'.join(map(str, sorted(episodes)))} validation levels; on the test levels, ± over runs) and the "
            "spread over seeds, which Table 4.1 shows.", "",
            "| policy | seed | file | validation length (success) | test SPL | test success | test length |",
            "|---|---|---|---|---|---|---|", *rows]


def write_readme_table(shipped_dir: Path, metrics: dict) -> None:
    rows = ["| policy | env steps | wall time | SPL | success | length | argmax length (success) | thesis length − 1 |",
            "|---|---|---|---|---|---|---|---|"]
    for env, agent in AGENT_ROWS:
        m = metrics.get(f"{env}_{agent}")
        if m is None:
            continue
        t, a = m["test"], m.get("test_argmax")
        argmax = "n/a" if a is None else f"{_fmt(a['length'], 1)} ({a['success']['mean']:.2f})"
        wall = "n/a" if m.get("wall_seconds") is None else f"{m['wall_seconds'] / 3600:.1f} h"
        rows.append(f"| {env}_{agent} | {m['env_steps']:,} | {wall} | {_fmt(t['spl'], 2)} | "
                    f"{_fmt(t['success'], 2)} | {_fmt(t['length'], 1)} | {argmax} | {thesis_text(env, agent)['length']} |")
    rows += _seed_rows(metrics)
    readme = shipped_dir / "README.md"
    text = readme.read_text() if readme.is_file() else ""
    begin, end = "<!-- metrics:begin -->", "<!-- metrics:end -->"
    table = begin + "\n" + markdown_header(SHIPPED_BY) + "\n".join(rows) + "\n" + end
    if begin in text and end in text:
        text = text[: text.index(begin)] + table + text[text.index(end) + len(end):]
    else:
        text += "\n" + table + "\n"
    readme.write_text(text)
