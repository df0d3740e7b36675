"""Gaussian scenes (thesis 3.2.2): three blue spots whose intensity is the target density."""

from __future__ import annotations

import numpy as np

from .base import NUM_TARGETS, VIEW, Scene, cut_views, draw_start, draw_targets_2d, level_rng

NUM_SPOTS = 3


def _kernel_1d(centre: float, length: int, side: int) -> np.ndarray:
    """One axis of a truncated, normalised Gaussian kernel of side `side` centred at `centre`."""
    sigma = side / 6.0
    coords = np.arange(length, dtype=np.float64) - centre
    k = np.exp(-0.5 * (coords / sigma) ** 2)
    k[np.abs(coords) > side / 2.0] = 0.0  # the kernel is a K×K patch, not infinite
    return k / (np.sqrt(2.0 * np.pi) * sigma)  # normalised: the 2D kernel sums to ~1


def target_density(rng: np.random.Generator, grid: tuple[int, int]) -> np.ndarray:
    """The min-max normalised sum of three Gaussian spots, float64 [(64H), (64W)] in [0, 1]."""
    h_px, w_px = grid[0] * VIEW, grid[1] * VIEW
    side = int(np.floor(0.75 * min(grid))) * VIEW
    t = np.zeros((h_px, w_px))
    for _ in range(NUM_SPOTS):
        cy, cx = rng.uniform(0, h_px), rng.uniform(0, w_px)
        # a separable Gaussian is the outer product of two 1D kernels: O(H+W), not O(HW·K²)
        t += np.outer(_kernel_1d(cy, h_px, side), _kernel_1d(cx, w_px, side))
    t -= t.min()
    peak = t.max()
    return t / peak if peak > 0 else t


def _sample_distinct(rng: np.random.Generator, weights: np.ndarray, k: int) -> np.ndarray:
    """Draw k distinct indices with probability proportional to `weights` (inverse CDF).

    `rng.choice(replace=False, p=...)` is ~10× slower on 400k pixels; redrawing a
    duplicate is equivalent to sampling without replacement.
    """
    cdf = np.cumsum(weights)
    picked: list[int] = []
    while len(picked) < k:
        idx = int(np.searchsorted(cdf, rng.uniform(0.0, cdf[-1]), side="right"))
        idx = min(idx, weights.size - 1)
        if idx not in picked:
            picked.append(idx)
    return np.array(picked, dtype=np.int64)


def generate_gaussian(level: int, grid: tuple[int, int] = (10, 10)) -> Scene:
    """Build one Gaussian level: the blue spot image, three red targets and a start cell."""
    rng = level_rng("gaussian", level, grid)
    t = target_density(rng, grid)
    image = np.empty(t.shape + (3,), dtype=np.uint8)
    white = np.round(255.0 * (1.0 - t)).astype(np.uint8)
    image[..., 0] = white
    image[..., 1] = white
    image[..., 2] = 255
    flat = _sample_distinct(rng, t.ravel(), NUM_TARGETS)
    target_px = np.stack(np.unravel_index(flat, t.shape), axis=1).astype(np.int64)
    cells = draw_targets_2d(image, target_px)
    start = draw_start(rng, grid)
    return Scene(
        level=int(level),
        views=cut_views(image, grid),
        target_cells=cells,
        start=start,
        image=image,
        extras={"density": t.astype(np.float32), "target_px": target_px},
    )
