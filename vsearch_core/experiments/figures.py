"""`vsearch reproduce figures`: Appendix B search paths, Appendix C memory maps, learning curves.

`vsearch reproduce figures --out figures` writes figures/appendix-b-search-paths.png and
figures/appendix-c-memory.png (beside the per-agent paths-*.png); those two are committed as
copies in vsearch_core/experiments/results/, which /results shows (GET /api/results/appendix/).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..agents.kinds import AGENT_KINDS
from ..baselines import BASELINES
from ..engine import SearchEngine
from ..envs.specs import SpecError, make_spec, test_levels
from ..evaluation import play_episodes
from ..extras import pyplot
from ..generated import generated_by, png_metadata
from ..policies import make_policy
from ..viz import draw_path, encode_png, pca_colour_maps, upscale_map

APPENDIX_B_LEVEL = test_levels(1)[0]
"""The one gaussian scene of Appendix B and C: the first test level (docs/RULES.md §4.6)."""
FIGURE_DPI = 72  # keeps each committed appendix PNG well under 300 KB


def _play_one(spec, agent: str, level: int, seed: int, record_memory: bool = False):
    policy = make_policy(agent, spec, seed=seed)
    engine = SearchEngine(spec, 1)
    return play_episodes(engine, policy, [level], seed, record_memory=record_memory)[0]


def search_path_figures(out_dir: Path, *, level: int | None = None, seed: int = 0, log=print) -> list[Path]:
    """One gaussian level, start and targets marked, with the path of every baseline and agent."""
    plt = pyplot()

    spec = make_spec("gaussian")
    level = APPENDIX_B_LEVEL if level is None else level
    scene = spec.generate(level)
    panels, written = [], []
    for agent in list(BASELINES) + list(AGENT_KINDS):
        try:
            record = _play_one(spec, agent, level, seed)
        except SpecError as err:
            log(f"skipping {agent}: {err}")
            continue
        img = draw_path(scene.image, record.positions, spec.grid, found_steps=record.found_steps, target_cells=record.target_cells)
        path = out_dir / f"paths-{agent}.png"
        path.write_bytes(encode_png(img))
        written.append(path)
        panels.append((agent, img, record))
    cols = min(3, len(panels))
    rows = int(np.ceil(len(panels) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4.3 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (agent, img, rec) in zip(axes.ravel(), panels):
        ax.imshow(img)
        ax.set_title(f"{agent}: {rec.steps} steps, SPL {rec.spl:.2f}", fontsize=10)
    fig.suptitle(f"Search paths on gaussian level {level} (circle: start, boxes: targets; the path goes dark to light)")
    fig.tight_layout()
    combined = out_dir / "appendix-b-search-paths.png"
    fig.savefig(combined, dpi=FIGURE_DPI, metadata=png_metadata(combined, generated_by(f"vsearch reproduce figures --out {out_dir}")))
    plt.close(fig)
    return [combined] + written


MEMORY_SNAPSHOTS = (0.25, 0.5, 0.75, 1.0)  # shares of the episode at which the map is shown


def memory_figure(out_dir: Path, *, env: str = "gaussian", level: int | None = None, seed: int = 0) -> Path:
    """Appendix C: the shipped spatial agent's path, then its PCA-coloured map over the episode.

    A second row plays an untrained spatial network of the same architecture on the same
    scene, for comparison (vsearch reproduce probe puts a number on the difference).
    """
    from .probe import play_with_memory, untrained_spatial

    plt = pyplot()
    spec = make_spec(env)
    level = APPENDIX_B_LEVEL if level is None else level
    scene = spec.generate(level)
    players = [("shipped spatial", make_policy("spatial", spec, seed=seed)), ("untrained spatial", untrained_spatial(env, seed))]
    cols = 1 + len(MEMORY_SNAPSHOTS)
    fig, axes = plt.subplots(len(players), cols, figsize=(3 * cols, 3.4 * len(players)), squeeze=False)
    for row, (name, policy) in zip(axes, players):
        record = play_with_memory(spec, policy, [level], seed)[0]
        if record.memory is None:
            raise SpecError(f"the {name} policy recorded no memory")
        maps = pca_colour_maps(record.memory)  # [steps + 1, H, W, 3], one PCA basis for the episode
        img = draw_path(scene.image, record.positions, spec.grid, found_steps=record.found_steps, target_cells=record.target_cells)
        row[0].imshow(img)
        row[0].set_title(f"{name}: {record.steps} steps", fontsize=9)
        for ax, share in zip(row[1:], MEMORY_SNAPSHOTS):
            t = max(1, round(share * record.steps))
            ax.imshow(upscale_map(maps[t], 16))
            ax.set_title(f"map after step {t}", fontsize=9)
        for ax in row:
            ax.axis("off")
    fig.suptitle(f"Spatial memory on {env} level {level} (first three PCA components as RGB; black: unwritten)", fontsize=10)
    fig.tight_layout()
    path = out_dir / "appendix-c-memory.png"
    fig.savefig(path, dpi=FIGURE_DPI, metadata=png_metadata(path, generated_by(f"vsearch reproduce figures --out {out_dir}")))
    plt.close(fig)
    return path


def curve_figures(out_dir: Path, run_dirs: list[Path]) -> list[Path]:
    """Learning curves (length and success, mean ± std over runs) from training run dirs."""
    from .curves import plot_curves

    written = []
    for metric in ("episode_length", "success"):
        written.append(plot_curves(run_dirs, out_dir / f"curves-{metric}.png", metric=metric))
    return written


def reproduce_figures(out_dir: Path, run_dirs: list[Path] | None = None, log=lambda m: print(m, file=sys.stderr)) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = search_path_figures(out_dir, log=log)
    try:
        written.append(memory_figure(out_dir))
    except SpecError as err:
        log(f"skipping the memory figure: {err}")
    if run_dirs:
        written += curve_figures(out_dir, run_dirs)
    return written
