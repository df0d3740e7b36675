"""The shipped policies against their bars: paired 95 % intervals on the test and the fresh block.

Each file `results/verdicts/<env>_<agent>_<block>.json` is the report of one
`vsearch compare --env ENV --agents AGENT BAR --levels BLOCK --runs 3 --out FILE`
(docs/RULES.md §4.5): the shipped policy against the baseline that sets its bar, level by
level. A row shipped over its training seeds (`vsearch campaign seeds RUN... --ship`) writes
both of its blocks itself, its seeds as agent A. This module reads them back for Table 4.1's
bar section and `/results`.
"""

from __future__ import annotations

import json
from pathlib import Path

VERDICTS_DIR = Path(__file__).with_name("results") / "verdicts"
BLOCKS = ("test", "fresh")  # the test levels of Table 4.1, and the declared fresh block (§4.5)
METRICS = ("length", "spl", "success")


def verdict_file(env: str, agent: str, block: str, directory: Path | None = None) -> Path:
    return (directory or VERDICTS_DIR) / f"{env}_{agent}_{block}.json"


def load_bar_verdicts(directory: Path | None = None) -> list[dict]:
    """One entry per (env, agent, block) that has a report, in a stable order.

    Each: env, agent, bar (the baseline), block, levels (how the report names them), runs,
    seeds (how many training seeds of the agent), and per metric the agent's and the bar's
    means, the paired difference, its 95 % interval and the verdict (better / tie / worse).
    """
    out = []
    for path in sorted((directory or VERDICTS_DIR).glob("*_*_*.json")):
        try:
            report = json.loads(path.read_text())
            env, agent, block = path.stem.split("_")
            entry = {
                "env": env, "agent": agent, "bar": report["b"]["agent"], "block": block,
                "levels": report["levels"], "runs": int(report["runs"]),
                "seeds": len(report["a"]["seeds"]),
                "metrics": {m: {k: report["metrics"][m][k] for k in ("a", "b", "difference", "ci95", "verdict")}
                            for m in METRICS},
            }
        except (OSError, ValueError, KeyError, TypeError):
            continue  # a report being written, or not one of these: not shown
        out.append(entry)
    order = {b: i for i, b in enumerate(BLOCKS)}
    return sorted(out, key=lambda e: (e["env"], e["agent"], order.get(e["block"], len(order))))


def difference_text(m: dict, digits: int) -> str:
    """"+1.2 [-0.3, +2.8] tie": a paired difference, its 95 % interval and its verdict."""
    low, high = m["ci95"]
    return f"{m['difference']:+.{digits}f} [{low:+.{digits}f}, {high:+.{digits}f}] {m['verdict']}"


def bars_markdown(entries: list[dict]) -> str:
    """Table 4.1's section on the agents' bars; empty where nothing was measured."""
    if not entries:
        return ""
    lines = [
        "",
        "## The agents against their bars (paired, 95 % CI)",
        "",
        "Each shipped policy against the vsearch baseline that sets its bar, on the same levels: the",
        "difference of the per-level means (agent − bar), its 95 % interval from a paired bootstrap over",
        "levels (and seeds, where there are several), and the verdict it reads: better or worse when the",
        "whole interval lies on one side of 0, else tie. Length here counts every episode, a failure at",
        "its steps. `test` is the 100 test levels, `fresh` the declared fresh block (docs/RULES.md §4.5);",
        "each written by `vsearch compare ... --out vsearch_core/experiments/results/verdicts/ENV_AGENT_BLOCK.json`.",
        "",
        "| env | agent | bar | levels | seeds | length (agent, bar) | Δ length [95 % CI] | Δ SPL [95 % CI] | Δ success [95 % CI] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        m = e["metrics"]
        lines.append(
            f"| {e['env']} | {e['agent']} | {e['bar']} | {e['block']}: {e['levels']} × {e['runs']} runs | {e['seeds']} | "
            f"{m['length']['a']:.1f}, {m['length']['b']:.1f} | {difference_text(m['length'], 1)} | {difference_text(m['spl'], 3)} | "
            f"{difference_text(m['success'], 3)} |")
    return "\n".join(lines) + "\n"
