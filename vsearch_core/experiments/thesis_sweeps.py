"""The thesis's Figures 4.1 and 4.2: their cells, and the authors' own training curve of each cell.

Kept apart from the plotting (`sweep_figures`) so that `vsearch campaign status` can set a sweep
trial beside its cell's curve without importing the figures' module and what it imports.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from .curves import csv_rows

FIGURES = {
    "figure-4-1": {"env": "gaussian", "cell": "grid", "thesis_runs": 4,
                   "title": "Fig. 4.1: size of the search space (gaussian)"},
    "figure-4-2": {"env": "terrain", "cell": "train_levels", "thesis_runs": 3,
                   "title": "Fig. 4.2: number of training levels (terrain)"},
}
REFERENCE_STEPS_END = 2**62
"""`reference_curve(..., until=REFERENCE_STEPS_END)`: the thesis's whole curve"""
REFERENCE_SWEEPS = Path(__file__).with_name("reference_sweeps.csv")
"""The thesis authors' own Fig. 4.1/4.2 training curves, mean ± std over their seeds per cell
(scripts/reference_sweeps.py made it from their logs): drawn dotted beside ours, to our budget."""


@functools.cache
def _reference_rows() -> tuple[dict[str, str], ...]:
    """reference_sweeps.csv, read once per process: every cell of a figure looks it up."""
    return tuple(csv_rows(REFERENCE_SWEEPS))


def reference_curve(figure: str, cell, agent: str, until: int) -> dict[str, np.ndarray] | None:
    """The thesis's training curve of one cell and agent to `until` env steps (through the first window
    that ends there or later, so that it can be read at `until`), or None where it has none."""
    key = "unlimited" if cell in (None, "unlimited") else str(cell)
    rows = [r for r in _reference_rows() if r["figure"] == figure and r["cell"] == key and r["agent"] == agent]
    rows = [r for r in rows if int(r["step"]) < until] + [r for r in rows if int(r["step"]) >= until][:1]
    if not rows:
        return None
    return {k: np.array([float(r[k]) for r in rows]) for k in ("step", "length_mean", "length_std", "success_mean", "seeds")}
