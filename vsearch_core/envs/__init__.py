"""Environment specs and gymnasium faces; importing this registers the `vsearch/*` ids."""

from .search_env import SearchEnv, SearchVectorEnv, render_scene
from .specs import (
    DEFAULT_GRIDS,
    ENV_NAMES,
    NUM_TEST_LEVELS,
    TEST_LEVEL_START,
    EnvSpec,
    SpecError,
    make_spec,
    test_levels,
)

__all__ = [
    "DEFAULT_GRIDS", "ENV_NAMES", "NUM_TEST_LEVELS", "TEST_LEVEL_START", "EnvSpec", "SearchEnv",
    "SearchVectorEnv", "SpecError", "make_spec", "render_scene", "test_levels", "REGISTERED",
]

# id -> constructor kwargs; presets are plain kwargs, as in Minigrid
REGISTERED: dict[str, dict] = {
    "vsearch/Gaussian-v0": {"env": "gaussian"},
    "vsearch/Gaussian15x15-v0": {"env": "gaussian", "grid": (15, 15)},
    "vsearch/Gaussian20x20-v0": {"env": "gaussian", "grid": (20, 20)},
    "vsearch/Terrain-v0": {"env": "terrain"},
    "vsearch/Camera-v0": {"env": "camera"},
}


def _register() -> None:
    import gymnasium as gym

    for env_id, kwargs in REGISTERED.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="vsearch_core.envs.search_env:SearchEnv",
                kwargs=kwargs,
                vector_entry_point="vsearch_core.envs.search_env:SearchVectorEnv",
                max_episode_steps=None,
            )


_register()
