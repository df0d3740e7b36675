"""`vsearch reproduce table`: every baseline and agent on every env, beside Table 4.1.

Each cell carries the mean ± std over runs (the thesis's protocol), the standard error
over levels, and a verdict against the fidelity tolerance that accounts for both
tables' uncertainty (docs/RULES.md §4.3).
"""

from __future__ import annotations

import json
import math
import shlex
import sys
from collections.abc import Callable
from importlib.metadata import entry_points
from pathlib import Path

from ..agents.kinds import AGENT_KINDS
from ..baselines import BASELINES
from ..envs.specs import ENV_NAMES, NUM_TEST_LEVELS, NUM_TEST_RUNS, SpecError, make_spec
from ..evaluation import evaluate
from ..generated import generated_by, markdown_header
from ..policies import make_policy
from ..thesis import SHIPPED_TABLE, TABLE_4_1, TOLERANCE, thesis_row
from .verdicts import bars_markdown, load_bar_verdicts

METRICS = ("spl", "success", "length")
THESIS_LEVELS = NUM_TEST_LEVELS
THESIS_RUNS = NUM_TEST_RUNS
# A cell outside its tolerance by at most this many combined standard errors is marked
# "uncertain" (≈): the two tables cannot tell it from a match. Beyond it: "outside" (✗).
UNCERTAINTY_K = 1.0
VERDICT_MARK = {"within": "✓", "uncertain": "≈", "outside": "✗", None: ""}
_VERDICT_ORDER = {"within": 0, "uncertain": 1, "outside": 2}
# Bumped whenever a scene generator changes, so cached evaluations of old scenes are not
# reused (terrain and camera: the noise refitted to the reference generator's statistics).
SCENES_REVISION = {"gaussian": 1, "terrain": 2, "camera": 2}

# Why a row differs, where the independent fidelity check found out; shown beside the row.
ROW_NOTES = {
    ("terrain", "exhaustive"): "the thesis's 3 runs ran high: on the thesis's levels the reference code's "
    "exhaustive averages 80.3–80.6 steps over 20–30 runs, against the thesis's 83.1 (the independent fidelity check)",
    ("camera", "random"): "run-to-run sd of success is about 0.05 (the independent fidelity check): the thesis's 0.62 and ours are "
    "both ordinary draws",
    ("camera", "exhaustive"): "two departures cancel: the fixed cube heights (docs/RULES.md §5.3) and the "
    "fixed-start, yaw-wrapping SPL (§5.1, §5.2)",
}
OLD_SCENE_AGENTS_NOTE = "trained and measured on the scenes before they were refitted to the reference generator's statistics"


def planned_rows(envs=ENV_NAMES, agents: list[str] | None = None) -> list[tuple[str, str]]:
    """(env, agent) pairs in the thesis's order: baselines first, then the memory agents."""
    rows = []
    for env in envs:
        names = agents or [n for n, cls in BASELINES.items() if cls.envs is None or env in cls.envs] + list(AGENT_KINDS)
        rows += [(env, a) for a in names if not (a in BASELINES and BASELINES[a].envs and env not in BASELINES[a].envs)]
    return rows


def human_rows(db_url: str) -> list[dict]:
    """Human rows from a study database, through the `vsearch.human_results` plugins.

    The studies package provides the reader, so the core never imports it.
    """
    rows: list[dict] = []
    for ep in entry_points(group="vsearch.human_results"):
        rows += ep.load()(db_url)
    return rows


def _row_spec(env: str, reference_camera_heights: bool):
    return make_spec(env, reference_camera_heights=reference_camera_heights and env == "camera")


def _cache_path(cache_dir: Path, spec, agent: str, levels: int, runs: int) -> Path:
    safe = agent.replace("/", "_").replace(".", "_")
    variant = "-refheights" if spec.reference_camera_heights else ""
    return cache_dir / f"{spec.name}{variant}-{safe}-{levels}x{runs}-s{SCENES_REVISION[spec.name]}.json"


def evaluate_row(
    env: str,
    agent: str,
    levels: int,
    runs: int,
    cache_dir: Path,
    on_episode_done=None,
    *,
    reference_camera_heights: bool = False,
    pool=None,
) -> dict:
    """One row's metrics with their standard errors over levels, reusing a cached evaluation."""
    spec = _row_spec(env, reference_camera_heights)
    path = _cache_path(cache_dir, spec, agent, levels, runs)
    if path.is_file():
        return json.loads(path.read_text())
    policy = make_policy(agent, spec)
    evaluation = evaluate(spec, policy, episodes=levels, runs=runs, on_episode_done=on_episode_done, pool=pool)
    summary = evaluation.summary(level_uncertainty=True)
    summary["agent"] = agent
    if spec.reference_camera_heights:
        summary["reference_camera_heights"] = True
    cache_dir.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary))
    return summary


def judge_cell(metric: str, env: str, ours: dict | None, thesis: dict | None) -> dict:
    """Δ, tolerance, combined uncertainty and verdict of one cell (docs/RULES.md §4.3).

    `thesis` is a `thesis_row` cell, so a length is already in steps (the thesis's printed
    length − 1: it counted the start cell) and Δ = ours − thesis on every metric. The
    combined uncertainty adds our standard error over levels to the thesis mean's: its
    3 runs' spread (std/√3) and its own 100 levels, which spread like ours (our
    per-level sd/√100).
    """
    cell: dict = {"ours": ours, "thesis": thesis, "diff": None, "verdict": None}
    if not thesis or not ours or ours.get("mean") is None:
        return cell
    diff = cell["diff"] = ours["mean"] - thesis["mean"]
    if metric == "length":
        tolerance = TOLERANCE["length_rel"][env] * thesis["mean"]
    else:
        tolerance = TOLERANCE[metric]
    cell["tolerance"] = tolerance
    se, sd_levels = ours.get("se"), ours.get("sd_levels")
    if se is None or sd_levels is None:  # an old evaluation without per-level figures: tolerance alone
        cell["uncertainty"] = None
        cell["verdict"] = "within" if abs(diff) <= tolerance else "outside"
        return cell
    thesis_se = math.sqrt((thesis.get("std") or 0.0) ** 2 / THESIS_RUNS + sd_levels**2 / THESIS_LEVELS)
    u = math.hypot(se, thesis_se)
    cell["uncertainty"] = u
    excess = abs(diff) - tolerance
    cell["verdict"] = "within" if excess <= 1e-12 else "uncertain" if excess <= UNCERTAINTY_K * u else "outside"
    return cell


def compare(ours: dict, env: str, agent: str, *, old_scenes: bool = False) -> dict:
    """Ours next to the thesis: each cell's difference and verdict, and the row's verdict."""
    ref = thesis_row(env, "human" if ours.get("kind") == "human" else agent)
    kind = ours.get("kind", "agent" if agent in AGENT_KINDS else "baseline")
    out = {"env": env, "agent": agent, "kind": kind}
    if ours.get("reference_camera_heights"):
        out["reference_camera_heights"] = True
    verdicts = []
    for m in METRICS:
        cell = judge_cell(m, env, ours.get(m), ref[m] if ref else None)
        out[m] = cell
        if cell["verdict"] is not None:
            verdicts.append(cell["verdict"])
    out["within_tolerance"] = all(v == "within" for v in verdicts) if ref and verdicts else None
    out["verdict"] = max(verdicts, key=_VERDICT_ORDER.get) if ref and verdicts else None
    notes = []
    if out["verdict"] == "uncertain":
        notes.append("outside the tolerance by less than the combined uncertainty")
    if ROW_NOTES.get((env, agent)) and kind == "baseline" and out["verdict"] != "within":
        notes.append(ROW_NOTES[(env, agent)])
    if old_scenes:
        notes.append(OLD_SCENE_AGENTS_NOTE)
    out["note"] = "; ".join(notes)
    return out


def _fmt(stat: dict | None, digits: int, with_se: bool = True) -> str:
    if not stat or stat.get("mean") is None:
        return "–"
    text = f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"
    if with_se and stat.get("se") is not None:
        text += f" [{stat['se']:.{digits}f}]"
    return text


def to_markdown(rows: list[dict], levels: int, runs: int, bars: list[dict] | None = None) -> str:
    """The table as markdown; `bars` (verdicts.load_bar_verdicts) adds the agents' paired bar section."""
    lines = [
        f"# Table 4.1, reproduced ({levels} test levels × {runs} runs)",
        "",
        "Ours: mean ± std over runs [standard error over levels]; the thesis: mean ± std over its 3 runs on",
        "its 100 levels. Length is in steps over successful episodes; the thesis counted the start cell",
        "too, so its column shows the thesis's printed length − 1. SPL uses the exact shortest",
        "search path from the fixed start cell, with yaw wrap on camera (docs/RULES.md §4).",
        "Δ is ours minus the thesis column. Each cell: ✓ within the fidelity tolerance (length 10%, camera 15%;",
        f"success 0.05; SPL 0.04); ≈ outside it by at most {UNCERTAINTY_K:g}× the combined uncertainty of both",
        "tables (our SE over levels, the thesis's std/√3 and its 100 levels); ✗ outside by more.",
        "The last mark is the row's worst cell (docs/RULES.md §4.3).",
        "",
        "| env | agent | SPL ours | SPL thesis | Δ | success ours | success thesis | Δ | length ours | length thesis − 1 | Δ | | note |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = []
        for m, d in (("spl", 2), ("success", 2), ("length", 1)):
            c = r[m]
            diff = "–" if c["diff"] is None else f"{c['diff']:+.{d}f} {VERDICT_MARK[c.get('verdict')]}".rstrip()
            cells += [_fmt(c["ours"], d), _fmt(c["thesis"], d, with_se=False), diff]
        mark = VERDICT_MARK[r.get("verdict")]
        env = r["env"] + (" (reference cube heights)" if r.get("reference_camera_heights") else "")
        lines.append(f"| {env} | {r['agent']} | " + " | ".join(cells) + f" | {mark} | {r.get('note', '')} |")
    return "\n".join(lines) + "\n" + bars_markdown(bars or [])


def save_table(table: dict, table_json: Path) -> None:
    """Write a table's .json and its .md beside it; the shipped table's .md also carries the bar verdicts."""
    bars = load_bar_verdicts() if table_json.resolve() == SHIPPED_TABLE.resolve() else None
    header = markdown_header(table["generated_by"]) if table.get("generated_by") else ""
    table_json.write_text(json.dumps(table, indent=2))
    table_json.with_suffix(".md").write_text(header + to_markdown(table["rows"], table["levels"], table["runs"], bars))


def reproduce_table(
    out_dir: Path,
    *,
    levels: int = THESIS_LEVELS,
    runs: int = THESIS_RUNS,
    envs=ENV_NAMES,
    agents: list[str] | None = None,
    db_url: str | None = None,
    reference_camera_heights: bool = False,
    progress: Callable[[int], None] | None = None,
    log: Callable[[str], None] = lambda msg: print(msg, file=sys.stderr),
) -> list[dict]:
    """Evaluate every row, write table-4-1.md and table-4-1.json, and return the rows.

    The rows of one env share one scene pool, so each level is built once.
    """
    from ..engine import ScenePool

    out_dir.mkdir(parents=True, exist_ok=True)
    cache = out_dir / "evaluations"
    rows = []
    pools: dict[str, ScenePool] = {}
    for env, agent in planned_rows(envs, agents):
        if env not in pools:
            pools.clear()  # one env's scenes at a time
            pools[env] = ScenePool(_row_spec(env, reference_camera_heights), levels + 1)
        try:
            ours = evaluate_row(env, agent, levels, runs, cache, on_episode_done=progress,
                                reference_camera_heights=reference_camera_heights, pool=pools[env])
        except SpecError as err:  # e.g. no shipped policy for this env: say so, keep going
            log(f"skipping {env}/{agent}: {err}")
            continue
        rows.append(compare(ours, env, agent))
    pools.clear()
    if db_url:
        for human in human_rows(db_url):
            if human["env"] in envs:
                rows.append(compare({**human, "kind": "human"}, human["env"], human.get("agent", "human")))
    import datetime
    import platform

    from .. import __version__

    measured = f"{datetime.date.today().isoformat()}, vsearch {__version__}, {platform.machine()} {platform.processor() or ''}".strip()
    written_by = shlex.join(["vsearch", "reproduce", "table", "--levels", str(levels), "--runs", str(runs), "--envs", *envs,
                             *(["--agents", *agents] if agents else []), *(["--db", "URL"] if db_url else []),
                             *(["--reference-camera-heights"] if reference_camera_heights else []), "--out", str(out_dir)])
    table = {"generated_by": generated_by(written_by), "levels": levels, "episodes": levels, "runs": runs, "measured": measured,
             "reference_camera_heights": bool(reference_camera_heights), "uncertainty_k": UNCERTAINTY_K, "rows": rows}
    save_table(table, out_dir / "table-4-1.json")
    return rows


def record_row(summary: dict, env: str, agent: str, note: str, table_json: Path) -> dict:
    """Put one measured row into a saved Table 4.1 (its .json and .md), replacing that env/agent's row.

    `summary` is an evaluation summary with each metric's level uncertainty merged in, as
    evaluate_row makes it. The table keeps its row order; a new row goes last.
    """
    table = json.loads(table_json.read_text())
    row = compare(summary, env, agent)
    row["note"] = "; ".join(n for n in (row["note"], note) if n)
    table["generated_by"] = generated_by("vsearch campaign ship RUN_DIR", previous=table.get("generated_by"))
    rows = table["rows"]
    at = next((i for i, r in enumerate(rows) if (r["env"], r["agent"]) == (env, agent)), None)
    if at is None:
        rows.append(row)
    else:
        rows[at] = row
    save_table(table, table_json)
    return row


def _automatic_notes() -> set[str]:
    return {"outside the tolerance by less than the combined uncertainty", OLD_SCENE_AGENTS_NOTE, *ROW_NOTES.values()}


def rejudge(table_json: Path) -> list[dict]:
    """Judge a saved table's rows again from their own measured cells (no episode is played).

    For a change in how rows are judged, not in what was measured: each row keeps its
    `ours` figures and the notes it was recorded with (which policy, how it was measured),
    and gets its Δ, verdicts and automatic notes afresh. Rewrites the .json and the .md (the
    shipped table's .md also gets the bar verdicts of `verdicts.py`). `vsearch reproduce rejudge`.
    """
    table = json.loads(table_json.read_text())
    automatic = _automatic_notes()
    rows = []
    for old in table["rows"]:
        ours = {m: old[m]["ours"] for m in METRICS}
        ours["kind"] = old["kind"]
        ours["reference_camera_heights"] = old.get("reference_camera_heights", False)
        row = compare(ours, old["env"], old["agent"])
        kept = [n for n in (old.get("note") or "").split("; ") if n and n not in automatic]
        row["note"] = "; ".join(n for n in (row["note"], *kept) if n)
        rows.append(row)
    table["rows"] = rows
    table["generated_by"] = generated_by(shlex.join(["vsearch", "reproduce", "rejudge", str(table_json)]),
                                         previous=table.get("generated_by"))
    save_table(table, table_json)
    return rows


def total_episodes(envs, agents, levels: int, runs: int) -> int:
    return len(planned_rows(envs, agents)) * levels * runs


__all__ = ["reproduce_table", "record_row", "rejudge", "planned_rows", "compare", "judge_cell", "to_markdown", "TABLE_4_1"]
