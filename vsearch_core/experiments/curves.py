"""Learning-curve figure like the thesis's Appendix A: mean ± std over runs of one env × agent."""

from __future__ import annotations

import csv
import json
import shlex
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..envs.specs import SpecError
from ..extras import pyplot
from ..generated import generated_by, png_metadata

LABELS = {"episode_return": "average return", "episode_length": "average episode length", "success": "success rate"}


def csv_rows(path: Path) -> list[dict[str, str]]:
    """A training log's rows (progress.csv, validation.csv) as dicts; [] when the file is missing."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def curve(rows: list[dict[str, str]], column: str, step: str = "global_step") -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of one column of a log, rows where it is missing (no finished episode) dropped."""
    kept = [r for r in rows if r.get(column) not in (None, "", "nan")]
    return np.array([float(r[step]) for r in kept]), np.array([float(r[column]) for r in kept])


def read_curve(run_dir: Path, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """(global_step, metric) of one run, rows without finished episodes dropped."""
    path = run_dir / "progress.csv"
    if not path.is_file():
        raise SpecError(f"{run_dir} has no progress.csv; is it a training run directory?")
    steps, values = curve(csv_rows(path), metric)
    if not len(steps):
        raise SpecError(f"{path} has no finished episodes yet")
    return steps, values


def _label(run_dir: Path) -> str:
    config_path = run_dir / "config.json"
    if config_path.is_file():
        config = json.loads(config_path.read_text())
        return f"{config['env']} {config['agent']}"
    return run_dir.name


def smoothed(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over `window` rows (fewer at the start), so that sparse episodes read as a curve."""
    if window <= 1:
        return values
    sums = np.cumsum(np.insert(values, 0, 0.0))
    counts = np.minimum(np.arange(1, len(values) + 1), window)
    return (sums[1:] - sums[np.maximum(np.arange(1, len(values) + 1) - window, 0)]) / counts


def plot_curves(run_dirs: list[Path], out: Path, *, metric: str = "episode_return", points: int = 100, smooth: int = 10) -> Path:
    """Group runs by env × agent, put them on a common step grid, draw mean ± std bands."""
    plt = pyplot()

    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
    for run_dir in run_dirs:
        steps, values = read_curve(run_dir, metric)
        groups[_label(run_dir)].append((steps, smoothed(values, smooth)))
    fig, ax = plt.subplots(figsize=(6, 4))
    for label, curves in sorted(groups.items()):
        end = min(steps[-1] for steps, _ in curves)
        start = max(steps[0] for steps, _ in curves)
        grid = np.linspace(start, end, points) if end > start else np.array([end])
        ys = np.stack([np.interp(grid, steps, values) for steps, values in curves])
        mean, std = ys.mean(axis=0), ys.std(axis=0)
        ax.plot(grid, mean, label=f"{label} (n={len(curves)})")
        ax.fill_between(grid, mean - std, mean + std, alpha=0.25)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(LABELS.get(metric, metric))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    written_by = shlex.join(["vsearch", "plot", "curves", *map(str, run_dirs), "--out", str(out), "--metric", metric,
                             "--points", str(points), "--smooth", str(smooth)])
    fig.savefig(out, dpi=120, metadata=png_metadata(out, generated_by(written_by)))
    plt.close(fig)
    return out
