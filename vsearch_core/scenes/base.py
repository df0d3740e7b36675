"""The scene contract shared by every environment: what a level generates."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

VIEW = 64  # side of one observation in pixels (docs/RULES.md §1)
NUM_TARGETS = 3  # targets per scene, in every environment (docs/RULES.md §1)
TARGET_PX = 8  # side of a drawn 2D target square
TARGET_RGB = (255, 0, 0)


def draw_start(rng: np.random.Generator, grid: tuple[int, int]) -> np.ndarray:
    """The start cell, uniform over the grid (docs/RULES.md §1): a row draw, then a column draw.

    Each generator calls this at its own fixed point in its draw order, so levels stay identical.
    """
    return np.array([rng.integers(grid[0]), rng.integers(grid[1])], dtype=np.int64)


@dataclass(frozen=True)
class Scene:
    """Everything one level fixes: the views at every cell, the targets and the start.

    `views[row, col]` is the exact 64×64 RGB observation at that cell, so stepping is
    a gather and never renders. `image` is the picture a person looks at (the full
    top-down scene for 2D envs, a panorama for the camera env).
    """

    level: int
    views: np.ndarray  # uint8 [H, W, 64, 64, 3]
    target_cells: np.ndarray  # int64 [T, 2], (row, col); several may share a cell
    start: np.ndarray  # int64 [2]
    image: np.ndarray  # uint8 [h, w, 3]
    extras: dict = field(default_factory=dict)

    @property
    def grid(self) -> tuple[int, int]:
        return int(self.views.shape[0]), int(self.views.shape[1])


def level_rng(env_name: str, level: int, grid: tuple[int, int]) -> np.random.Generator:
    """The generator that fixes a level: the same on every machine and in every process.

    PCG64 seeded through SeedSequence is stable across numpy versions and platforms;
    the env name and grid are mixed in so that level 7 of two envs are unrelated.
    """
    salt = zlib.crc32(env_name.encode())
    return np.random.default_rng(np.random.SeedSequence([int(level), salt, int(grid[0]), int(grid[1])]))


def cut_views(image: np.ndarray, grid: tuple[int, int]) -> np.ndarray:
    """Cut a (64H)×(64W) top-down image into its [H, W, 64, 64, 3] cell views, no resizing."""
    h, w = grid
    assert image.shape[:2] == (h * VIEW, w * VIEW), (image.shape, grid)
    return np.ascontiguousarray(image.reshape(h, VIEW, w, VIEW, 3).transpose(0, 2, 1, 3, 4))


def draw_targets_2d(image: np.ndarray, target_px: np.ndarray) -> np.ndarray:
    """Draw 8×8 red squares at the target pixels, shifted to lie fully inside their cell.

    Returns the target cells `pixel // 64` as int64 [T, 2]. `target_px` is [T, 2] (y, x).
    """
    cells = (target_px // VIEW).astype(np.int64)
    half = TARGET_PX // 2
    for (y, x), (r, c) in zip(target_px, cells):
        y0 = int(np.clip(y - half, r * VIEW, (r + 1) * VIEW - TARGET_PX))
        x0 = int(np.clip(x - half, c * VIEW, (c + 1) * VIEW - TARGET_PX))
        image[y0 : y0 + TARGET_PX, x0 : x0 + TARGET_PX] = TARGET_RGB
    return cells
