"""Scene drawings tell the truth: found targets green, missed ones red (the practice caption)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from vsearch_core import viz
from vsearch_core.viz import TARGET_FOUND_RGB, TARGET_MISSED_RGB, draw_path

DRAW_JS = Path(__file__).resolve().parents[1] / "webui" / "static" / "draw.js"


def _box_colour(image: np.ndarray, cell: tuple[int, int], px: int) -> tuple[int, int, int]:
    r, c = cell
    return tuple(int(v) for v in image[r * px + 2, c * px + px // 2])  # the box's top edge


def test_found_targets_are_green_and_missed_ones_red_up_to_the_step():
    px, grid = 32, (4, 4)
    image = np.full((grid[0] * px, grid[1] * px, 3), 255, np.uint8)
    positions = [(0, 0), (0, 0), (0, 1), (0, 1)]  # INDICATE at (0,0), move right, INDICATE at (0,1)
    targets = [(0, 0), (0, 1), (0, 1), (3, 3)]  # two share (0,1): one press finds both
    out = draw_path(image, positions, grid, found_steps=[1, 3, 3], target_cells=targets)
    assert _box_colour(out, (0, 0), px) == TARGET_FOUND_RGB
    assert _box_colour(out, (0, 1), px) == TARGET_FOUND_RGB
    assert _box_colour(out, (3, 3), px) == TARGET_MISSED_RGB
    partial = draw_path(image, positions, grid, upto=1, found_steps=[1, 3, 3], target_cells=targets)
    assert _box_colour(partial, (0, 0), px) == TARGET_FOUND_RGB
    assert _box_colour(partial, (0, 1), px) == TARGET_MISSED_RGB  # not found yet at step 1


def test_the_pages_palette_is_viz_colours():
    """webui/static/draw.js draws the same marks in the browser: the same four colours, so they cannot drift."""
    source = DRAW_JS.read_text(encoding="utf-8")
    js = {
        name: tuple(int(v) for v in values.split(","))
        for name, values in re.findall(r"^export const (\w+_RGB) = \[([\d,\s]+)\];", source, re.MULTILINE)
    }
    for name in ("START_RGB", "FOUND_RGB", "TARGET_FOUND_RGB", "TARGET_MISSED_RGB"):
        assert name in js, f"draw.js has no `export const {name} = [r, g, b];`"
        assert js[name] == tuple(getattr(viz, name)), (name, js[name], getattr(viz, name))
    # the path ramp's ends, which draw.js keeps as PATH_EARLY_RGB and PATH_LATE_RGB
    assert js["PATH_EARLY_RGB"] == viz._path_colour(0.0)
    assert js["PATH_LATE_RGB"] == viz._path_colour(1.0)
