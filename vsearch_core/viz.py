"""Pictures of episodes: paths over scenes and PCA colour maps of the spatial memory."""

from __future__ import annotations

import cv2
import numpy as np

# every mark has a colour of its own, apart from the path's purple → yellow (webui/static/replay.js)
START_RGB = (255, 255, 255)
FOUND_RGB = (0, 220, 255)
TARGET_FOUND_RGB = (0, 200, 0)  # a found target's box: green, as the practice feedback's caption says
TARGET_MISSED_RGB = (255, 0, 0)  # one not found (yet, at step `upto`): red


def _path_colour(t: float) -> tuple[int, int, int]:
    """Early steps dark purple, late steps yellow, so time reads off the colour."""
    r = int(68 + t * (253 - 68))
    g = int(1 + t * (231 - 1))
    b = int(84 + t * (37 - 84))
    return r, g, b


def draw_path(
    image: np.ndarray,
    positions,
    grid: tuple[int, int],
    *,
    upto: int | None = None,
    found_steps=(),
    target_cells=(),
    wrap_cols: bool = False,
) -> np.ndarray:
    """The top-down scene with the path (cell centres) drawn up to step `upto`.

    Each target gets a box: green once an INDICATE in its cell has found it (by `upto`),
    red otherwise. Targets that share a cell are found by one press, so share a colour.
    """
    out = image.copy()
    h, w = grid
    cell_h, cell_w = out.shape[0] / h, out.shape[1] / w
    pos = list(positions)[: (len(positions) if upto is None else upto + 1)]

    def centre(p):
        return int((p[1] + 0.5) * cell_w), int((p[0] + 0.5) * cell_h)

    n = max(len(pos) - 1, 1)
    for i in range(1, len(pos)):
        a, b = pos[i - 1], pos[i]
        if wrap_cols and abs(a[1] - b[1]) > 1:
            continue  # a wrap-around move would cross the whole image
        cv2.line(out, centre(a), centre(b), _path_colour(i / n), max(2, int(cell_w // 16)), cv2.LINE_AA)
    found_cells = set()
    if pos:
        cv2.circle(out, centre(pos[0]), max(4, int(cell_w // 8)), START_RGB, -1, cv2.LINE_AA)
        cv2.circle(out, centre(pos[0]), max(4, int(cell_w // 8)), (0, 0, 0), 1, cv2.LINE_AA)
        for s in found_steps:
            if s < len(pos):
                cell = pos[s - 1] if s >= 1 else pos[0]  # INDICATE does not move: the cell of the press
                found_cells.add((int(cell[0]), int(cell[1])))
                cv2.drawMarker(out, centre(cell), FOUND_RGB, cv2.MARKER_STAR, int(cell_w // 2), 2)
    for r, c in target_cells:
        x0, y0 = int(c * cell_w), int(r * cell_h)
        colour = TARGET_FOUND_RGB if (int(r), int(c)) in found_cells else TARGET_MISSED_RGB
        cv2.rectangle(out, (x0 + 2, y0 + 2), (int(x0 + cell_w) - 3, int(y0 + cell_h) - 3), colour, 2)
    return out


def pca_colour_maps(memory: np.ndarray) -> np.ndarray:
    """RGB maps [T, H, W, 3] of a spatial memory [T, C, H, W], one PCA basis for the episode.

    As in the thesis's Appendix C, the three principal components of every stored
    feature vector over the whole episode become the red, green and blue channels.
    """
    mem = np.asarray(memory, dtype=np.float64)
    t, c, h, w = mem.shape
    feats = mem.transpose(0, 2, 3, 1).reshape(-1, c)
    written = np.abs(feats).sum(axis=1) > 0  # unwritten cells stay black
    out = np.zeros((t * h * w, 3))
    if written.sum() >= 2:
        x = feats[written]
        mean = x.mean(axis=0)
        _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
        k = min(3, vt.shape[0])
        proj = (x - mean) @ vt[:k].T
        lo, hi = proj.min(axis=0), proj.max(axis=0)
        proj = (proj - lo) / np.where(hi > lo, hi - lo, 1.0)
        out[np.flatnonzero(written)[:, None], np.arange(k)[None, :]] = proj
    return (out.reshape(t, h, w, 3) * 255).round().astype(np.uint8)


def upscale_map(rgb_map: np.ndarray, cell_px: int = 32) -> np.ndarray:
    """Crisp nearest-neighbour upscaling of an [H, W, 3] map for display."""
    return cv2.resize(rgb_map, None, fx=cell_px, fy=cell_px, interpolation=cv2.INTER_NEAREST)


def encode_png(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()

