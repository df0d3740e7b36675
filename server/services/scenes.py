"""Scenes of levels as the pages see them: cached generation, and a replay's scene with its path drawn."""

from __future__ import annotations

import numpy as np

from server.core import models
from server.core.caches import Caches
from vsearch_core.envs.specs import make_spec
from vsearch_core.scenes.base import Scene
from vsearch_core.viz import draw_path, encode_png


def cached_scene(caches: Caches, env: str, grid: tuple[int, int], level: int) -> Scene:
    """A level's scene (cached: the camera panorama takes a while to render)."""
    grid = tuple(grid)
    return caches.scenes.get((env, grid, int(level)), lambda: make_spec(env, grid).generate(level))


def scene_image(caches: Caches, env: str, grid: tuple[int, int], level: int) -> np.ndarray:
    return cached_scene(caches, env, grid, level).image


def scene_png(caches: Caches, r: models.Replay, upto: int | None = None) -> bytes:
    """The replay's scene as PNG with its path up to step `upto`, found events and targets."""
    d = r.data
    spec = make_spec(r.env, (r.grid_h, r.grid_w))
    image = draw_path(scene_image(caches, r.env, spec.grid, r.level), d["positions"], spec.grid, upto=upto,
                      found_steps=[s for s in d["found_steps"] if upto is None or s <= upto],
                      target_cells=d["target_cells"], wrap_cols=spec.wrap_cols)
    return encode_png(image)
