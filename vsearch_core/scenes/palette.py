"""The earth palette: water, land, mountains and snow by height in [0, 1] (docs/RULES.md §2)."""

from __future__ import annotations

import numpy as np

WATER_LINE = 0.27
MOUNTAIN_LINE = 0.55
SNOW_LINE = 0.78

# Each band is a linear ramp from its lower to its upper colour; bands meet with a
# hard edge, so a coastline or snow line reads as a line, as on a map.
_BANDS = (
    (0.0, WATER_LINE, (12, 36, 110), (64, 140, 215)),  # deep to shallow water
    (WATER_LINE, MOUNTAIN_LINE, (120, 186, 78), (58, 132, 46)),  # grass
    (MOUNTAIN_LINE, SNOW_LINE, (190, 164, 118), (118, 90, 62)),  # tan to brown rock
    (SNOW_LINE, 1.0, (228, 230, 234), (255, 255, 255)),  # snow
)
LUT_SIZE = 256


def _build_lut() -> np.ndarray:
    heights = np.arange(LUT_SIZE) / (LUT_SIZE - 1)
    lut = np.zeros((LUT_SIZE, 3), np.float64)
    for lo, hi, c_lo, c_hi in _BANDS:
        inside = (heights >= lo) & (heights <= hi)
        f = ((heights[inside] - lo) / (hi - lo))[:, None]
        lut[inside] = (1.0 - f) * np.array(c_lo) + f * np.array(c_hi)
    return np.round(lut).astype(np.uint8)


LUT = _build_lut()  # uint8 [256, 3]; entry i colours height i/255


def pack_rgb(rgb: np.ndarray) -> np.ndarray:
    """Pack uint8 RGB rows [..., 3] into uint32 RGBA words (A = 0), for a one-word gather."""
    rgba = np.zeros(rgb.shape[:-1] + (4,), np.uint8)
    rgba[..., :3] = rgb
    return rgba.view(np.uint32)[..., 0]


def unpack_rgb(words: np.ndarray) -> np.ndarray:
    """The uint8 RGB image [..., 3] of packed uint32 RGBA words, contiguous."""
    return np.ascontiguousarray(words.view(np.uint8).reshape(words.shape + (4,))[..., :3])


PACKED_LUT = pack_rgb(LUT)


def lut_index(height: np.ndarray) -> np.ndarray:
    """The palette entry (intp) of each height in [0, 1]: the nearest of i/255."""
    return np.clip(height * np.float32(LUT_SIZE - 1) + np.float32(0.5), 0, LUT_SIZE - 1).astype(np.intp)


def colour(height: np.ndarray) -> np.ndarray:
    """Colour heights in [0, 1] (any shape) as uint8 RGB with a trailing axis of 3."""
    return unpack_rgb(np.take(PACKED_LUT, lut_index(height)))
