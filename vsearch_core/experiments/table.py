"""`vsearch reproduce table`: every baseline and agent on every env, beside Table 4.1."""

from __future__ import annotations

import json
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import Callable

from ..baselines import BASELINES
from ..envs.specs import ENV_NAMES, SpecError, make_spec
from ..evaluation import evaluate
from ..policies import make_policy
from .thesis import TABLE_4_1, TOLERANCE, thesis_row

METRICS = ("spl", "success", "length")


def planned_rows(envs=ENV_NAMES, agents: list[str] | None = None) -> list[tuple[str, str]]:
    """(env, agent) pairs in the thesis's order: baselines first, then the memory agents."""
    rows = []
    for env in envs:
        names = agents or [n for n, cls in BASELINES.items() if cls.envs is None or env in cls.envs] + ["temporal", "spatial"]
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


def _cache_path(cache_dir: Path, env: str, agent: str, episodes: int, runs: int) -> Path:
    safe = agent.replace("/", "_").replace(".", "_")
    return cache_dir / f"{env}-{safe}-{episodes}x{runs}.json"


def evaluate_row(env: str, agent: str, episodes: int, runs: int, cache_dir: Path, on_episode_done=None) -> dict:
    """One row's metrics, reusing a finished evaluation from the cache when there is one."""
    path = _cache_path(cache_dir, env, agent, episodes, runs)
    if path.is_file():
        return json.loads(path.read_text())
    spec = make_spec(env)
    policy = make_policy(agent, spec)
    summary = evaluate(spec, policy, episodes=episodes, runs=runs, on_episode_done=on_episode_done).summary()
    summary["agent"] = agent
    cache_dir.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary))
    return summary


def compare(ours: dict, env: str, agent: str) -> dict:
    """Ours next to the thesis, with the difference in each cell and the fidelity verdict."""
    ref = thesis_row(env, "human" if ours.get("kind") == "human" else agent)
    out = {"env": env, "agent": agent, "kind": ours.get("kind", "agent" if agent in ("temporal", "spatial") else "baseline")}
    within = True
    for m in METRICS:
        cell = {"ours": ours.get(m), "thesis": ref[m] if ref else None, "diff": None}
        if ref and ours.get(m) and ours[m]["mean"] is not None:
            cell["diff"] = ours[m]["mean"] - ref[m]["mean"]
            if m == "length":
                # the thesis counted the start cell: its steps are length - 1 (SPEC §6)
                ref_steps = ref[m]["mean"] - 1
                cell["diff_vs_steps"] = ours[m]["mean"] - ref_steps
                within &= abs(cell["diff_vs_steps"]) <= TOLERANCE["length_rel"][env] * ref_steps
            else:
                within &= abs(cell["diff"]) <= TOLERANCE[m]
        out[m] = cell
    out["within_tolerance"] = bool(within) if ref else None
    return out


def _fmt(stat: dict | None, digits: int) -> str:
    if not stat or stat.get("mean") is None:
        return "–"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def to_markdown(rows: list[dict], episodes: int, runs: int) -> str:
    lines = [
        f"# Table 4.1, reproduced ({episodes} test levels × {runs} runs; mean ± std over runs)",
        "",
        "Length is in steps over successful episodes; the thesis counted the start cell too (+1),",
        "so the length tolerance is checked against the thesis's length − 1. SPL uses the exact shortest",
        "search path from the fixed start cell (SPEC §4).",
        "Δ is ours minus the thesis. ✓ marks a row within the fidelity tolerances (length 10%, camera 15%; success 0.05; SPL 0.04).",
        "",
        "| env | agent | SPL ours | SPL thesis | Δ | success ours | success thesis | Δ | length ours | length thesis | Δ | |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = []
        for m, d in (("spl", 2), ("success", 2), ("length", 1)):
            c = r[m]
            diff = "–" if c["diff"] is None else f"{c['diff']:+.{d}f}"
            cells += [_fmt(c["ours"], d), _fmt(c["thesis"], d), diff]
        mark = {True: "✓", False: "✗", None: ""}[r["within_tolerance"]]
        lines.append(f"| {r['env']} | {r['agent']} | " + " | ".join(cells) + f" | {mark} |")
    return "\n".join(lines) + "\n"


def reproduce_table(
    out_dir: Path,
    *,
    episodes: int = 100,
    runs: int = 3,
    envs=ENV_NAMES,
    agents: list[str] | None = None,
    db_url: str | None = None,
    progress: Callable[[int], None] | None = None,
    log: Callable[[str], None] = lambda msg: print(msg, file=sys.stderr),
) -> list[dict]:
    """Evaluate every row, write table-4-1.md and table-4-1.json, and return the rows."""
    out_dir.mkdir(parents=True, exist_ok=True)
    cache = out_dir / "evaluations"
    rows = []
    for env, agent in planned_rows(envs, agents):
        try:
            ours = evaluate_row(env, agent, episodes, runs, cache, on_episode_done=progress)
        except SpecError as err:  # e.g. no shipped policy for this env: say so, keep going
            log(f"skipping {env}/{agent}: {err}")
            continue
        rows.append(compare(ours, env, agent))
    if db_url:
        for human in human_rows(db_url):
            if human["env"] in envs:
                rows.append(compare({**human, "kind": "human"}, human["env"], human.get("agent", "human")))
    import datetime
    import platform

    from .. import __version__

    measured = f"{datetime.date.today().isoformat()}, vsearch {__version__}, {platform.machine()} {platform.processor() or ''}".strip()
    table = {"episodes": episodes, "runs": runs, "measured": measured, "rows": rows}
    (out_dir / "table-4-1.json").write_text(json.dumps(table, indent=2))
    (out_dir / "table-4-1.md").write_text(to_markdown(rows, episodes, runs))
    return rows


def total_episodes(envs, agents, episodes: int, runs: int) -> int:
    return len(planned_rows(envs, agents)) * episodes * runs


__all__ = ["reproduce_table", "planned_rows", "compare", "to_markdown", "TABLE_4_1"]
