"""The earth palette: water, land, mountains and snow by height in [0, 1] (SPEC §2)."""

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


def colour(height: np.ndarray) -> np.ndarray:
    """Colour heights in [0, 1] (any shape) as uint8 RGB with a trailing axis of 3."""
    index = np.clip(height * (LUT_SIZE - 1) + 0.5, 0, LUT_SIZE - 1).astype(np.intp)
    return np.take(LUT, index, axis=0)
