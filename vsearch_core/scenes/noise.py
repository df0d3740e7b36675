"""Fractal gradient (Perlin) noise on a pixel grid, vectorised with numpy only.

Perlin noise at pixel (y, x) is a fade-weighted sum over the four lattice corners of
`g(corner) · (pixel - corner)`. On a regular pixel grid every factor of that sum
depends on y alone or on x alone, so one octave is exactly

    noise = Wy @ Gx @ Vx.T + Vy @ Gy @ Wx.T

where `Gx, Gy` are the lattice gradient components and `W*` (fade weights) and `V*`
(fade weights times the offset to the corner) are sparse [pixels, lattice] matrices
with two non-zeros per row. All octaves then collapse into one matrix product, which
makes a 1024² field cost a few milliseconds.
"""

from __future__ import annotations

import numpy as np

PERIOD = 310.0  # base period in pixels; with the two below it matches the reference field (docs/RULES.md §2.2)
OCTAVES = 4
LACUNARITY = 2.1
GAIN = 0.5


def _fade(f: np.ndarray) -> np.ndarray:
    """Perlin's quintic fade 6f^5 - 15f^4 + 10f^3: C2-continuous across lattice lines."""
    return f * f * f * (f * (f * 6.0 - 15.0) + 10.0)


def _axis_matrices(n: int, period: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """The weight matrix W and the weighted-offset matrix V of one axis, both [n, lattice]."""
    p = (np.arange(n, dtype=np.float64) + offset) / period
    i0 = np.floor(p).astype(np.int64)
    f = p - i0
    w = _fade(f)
    lattice = int(i0[-1]) + 2
    rows = np.arange(n)
    weights = np.zeros((n, lattice))
    offsets = np.zeros((n, lattice))
    weights[rows, i0] = 1.0 - w
    weights[rows, i0 + 1] = w
    offsets[rows, i0] = (1.0 - w) * f
    offsets[rows, i0 + 1] = w * (f - 1.0)
    return weights, offsets


def fractal_noise(
    rng: np.random.Generator,
    shape: tuple[int, int],
    period: float = PERIOD,
    octaves: int = OCTAVES,
    lacunarity: float = LACUNARITY,
    gain: float = GAIN,
) -> np.ndarray:
    """Sum `octaves` Perlin octaves over an image of `shape`; float64, roughly in [-1, 1].

    Octave k has period `period / lacunarity**k` and amplitude `gain**k`. Each octave
    gets its own random unit gradients and a random sub-period lattice offset, so
    lattice lines of different octaves never line up. Every draw comes from `rng`.
    """
    ny, nx = shape
    left, right = [], []
    for k in range(octaves):
        octave_period = period / lacunarity**k
        amplitude = gain**k
        off_y, off_x = rng.uniform(0.0, octave_period, size=2)
        wy, vy = _axis_matrices(ny, octave_period, off_y)
        wx, vx = _axis_matrices(nx, octave_period, off_x)
        angle = rng.uniform(0.0, 2.0 * np.pi, size=(wy.shape[1], wx.shape[1]))
        gx, gy = np.cos(angle), np.sin(angle)
        left += [amplitude * (wy @ gx), amplitude * (vy @ gy)]
        right += [vx, wx]
    return np.concatenate(left, axis=1) @ np.concatenate(right, axis=1).T


def normalised_noise(rng: np.random.Generator, shape: tuple[int, int], **kwargs: float) -> np.ndarray:
    """Fractal noise min-max normalised to [0, 1], as float32."""
    noise = fractal_noise(rng, shape, **kwargs)
    lo, hi = noise.min(), noise.max()
    return ((noise - lo) / (hi - lo)).astype(np.float32)
