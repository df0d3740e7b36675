"""The terrain scene (thesis 3.2.3): an island map seen from above, targets along the shores."""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from vsearch_core.scenes import palette
from vsearch_core.scenes.base import NUM_TARGETS, VIEW, Scene, cut_views, draw_start, draw_targets_2d, level_rng
from vsearch_core.scenes.noise import normalised_noise

GAMMA_RANGE = (0.5, 5.0)
TREE_LINE = (0.5, 0.75)  # the band [lo, hi) where trees and targets stand
N_TREES = 50
TREE_RADIUS = 4
TREE_RGB = (0, 63, 0)
# A level whose tree line holds fewer pixels than this is redrawn (see generate_terrain).
MIN_TREE_LINE_PX = 256
MAX_ATTEMPTS = 100


def tree_line_mask(height: np.ndarray, band: tuple[float, float] = TREE_LINE) -> np.ndarray:
    """The pixels where trees and targets may stand: `band[0] <= height < band[1]`."""
    return (height >= band[0]) & (height < band[1])


def terrain_height(
    rng: np.random.Generator,
    shape: tuple[int, int],
    gamma_range: tuple[float, float],
    band: tuple[float, float] = TREE_LINE,
    min_band_px: int = MIN_TREE_LINE_PX,
) -> tuple[np.ndarray, float, np.ndarray]:
    """Draw a height map in [0, 1] whose tree-line band is usable; returns (height, γ, band pixels).

    The height is normalised fractal noise raised to `γ ~ U(gamma_range)`. A very large
    or small γ can squeeze the band to a few pixels; such a draw is thrown away and the
    noise and γ are drawn again from the same `rng`, so the result is still fixed by
    the generator. Shared by the terrain and camera scenes.
    """
    for _ in range(MAX_ATTEMPTS):
        noise = normalised_noise(rng, shape)
        gamma = float(rng.uniform(*gamma_range))
        height = np.power(noise, np.float32(gamma))
        band_px = np.flatnonzero(tree_line_mask(height, band))
        if band_px.size >= min_band_px:
            return height, gamma, band_px
    raise RuntimeError(f"no usable tree line in {MAX_ATTEMPTS} draws")


class TerrainLayout(NamedTuple):
    """Every random draw of a terrain level, before anything is drawn."""

    height: np.ndarray  # float32 [64H, 64W] in [0, 1]
    gamma: float
    tree_px: np.ndarray  # int64 [50, 2], y x
    target_px: np.ndarray  # int64 [3, 2], y x
    target_cells: np.ndarray  # int64 [3, 2], row col
    start: np.ndarray  # int64 [2]


def terrain_layout(level: int, grid: tuple[int, int] = (10, 10)) -> TerrainLayout:
    """The height map, trees, targets and start of `level`, in the generator's draw order.

    `generate_terrain` draws the scene from exactly this; the fidelity statistics
    (docs/RULES.md §2.2) use it alone, which skips the colouring and drawing.
    """
    grid = (int(grid[0]), int(grid[1]))
    rng = level_rng("terrain", level, grid)
    shape = (grid[0] * VIEW, grid[1] * VIEW)
    height, gamma, band_px = terrain_height(rng, shape, GAMMA_RANGE)
    tree_px = np.stack(np.unravel_index(band_px[rng.integers(0, band_px.size, N_TREES)], shape), axis=1)
    target_flat = band_px[rng.choice(band_px.size, NUM_TARGETS, replace=False)]
    target_px = np.stack(np.unravel_index(target_flat, shape), axis=1).astype(np.int64)
    start = draw_start(rng, grid)
    return TerrainLayout(height, gamma, tree_px.astype(np.int64), target_px, (target_px // VIEW).astype(np.int64), start)


def generate_terrain(level: int, grid: tuple[int, int] = (10, 10)) -> Scene:
    """Generate the terrain scene of `level`: the same bytes in every process.

    The image is (64H)×(64W): a coloured height map, 50 dark-green trees and 3 red
    targets, both drawn uniformly from the tree line `0.5 <= height < 0.75`; targets
    are distinct pixels and are drawn last. `extras` holds `height` (float32 [64H,
    64W] in [0, 1]), `target_px` (int64 [3, 2], y x), `tree_px` (int64 [50, 2]) and
    `gamma`.
    """
    grid = (int(grid[0]), int(grid[1]))
    layout = terrain_layout(level, grid)
    image = palette.colour(layout.height)
    for y, x in layout.tree_px:
        cv2.circle(image, (int(x), int(y)), TREE_RADIUS, TREE_RGB, thickness=-1)
    target_cells = draw_targets_2d(image, layout.target_px)
    return Scene(
        level=int(level),
        views=cut_views(image, grid),
        target_cells=target_cells,
        start=layout.start,
        image=image,
        extras={"height": layout.height, "target_px": layout.target_px, "tree_px": layout.tree_px, "gamma": layout.gamma},
    )
