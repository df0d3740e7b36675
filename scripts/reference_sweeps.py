"""Aggregate the thesis authors' Fig. 4.1/4.2 training logs into the table that `vsearch experiment plot` draws beside ours.

    python scripts/reference_sweeps.py TRAINING_CURVES_CSV [--out vsearch_core/experiments/reference_sweeps.csv]

The input has one row per (experiment, env, setting, agent, seed, step): a mean over a window
of 262,144 env steps of the training episode length (failures at 1000) and success. The output
has one row per figure, cell, agent and step: the mean and population std over the seeds (the
figures' mean ± std), and how many seeds there were. The `generalization` rows are labelled
`gaussian` in that log, but their unlimited cell is the terrain row's own runs value for value,
and the thesis draws Fig. 4.2 on terrain: they are read as terrain.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

import numpy as np

FIGURE_OF = {"scaling": "figure-4-1", "generalization": "figure-4-2"}
COLUMNS = ("figure", "cell", "agent", "step", "seeds", "length_mean", "length_std", "success_mean", "success_std")


def aggregate(rows: list[dict[str, str]]) -> list[dict[str, object]]:
    groups: dict[tuple, list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        if r["experiment"] in FIGURE_OF:
            cell = "unlimited" if r["setting"] in ("", "null") else str(int(r["setting"]))
            groups[FIGURE_OF[r["experiment"]], cell, r["agent"], int(r["step"])].append(r)
    out = []
    for (figure, cell, agent, step), members in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] == "unlimited",
                                                                                       int(kv[0][1]) if kv[0][1] != "unlimited" else 0,
                                                                                       kv[0][2], kv[0][3])):
        length = np.array([float(m["length"]) for m in members])
        success = np.array([float(m["success"]) for m in members])
        out.append({"figure": figure, "cell": cell, "agent": agent, "step": step, "seeds": len(members),
                    "length_mean": round(float(length.mean()), 2), "length_std": round(float(length.std()), 2),
                    "success_mean": round(float(success.mean()), 4), "success_std": round(float(success.std()), 4)})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path, help="the authors' training-curves.csv")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "vsearch_core" / "experiments"
                        / "reference_sweeps.csv")
    args = parser.parse_args()
    with args.source.open(newline="") as f:
        rows = aggregate(list(csv.DictReader(f)))
    with args.out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    print(f"{len(rows)} rows → {args.out}")


if __name__ == "__main__":
    main()
