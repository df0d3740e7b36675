"""Gymnasium faces of the engine: a single env (B=1) and a vector env (B=n)."""

from __future__ import annotations

from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from ..engine import NUM_ACTIONS, SearchEngine
from ..scenes.base import VIEW
from .specs import EnvSpec, SpecError, make_spec

ObsType = dict[str, np.ndarray]
OUTLINE_RGB = (255, 255, 0)


def observation_space(spec: EnvSpec) -> spaces.Dict:
    h, w = spec.grid
    return spaces.Dict(
        {
            "image": spaces.Box(0, 255, (VIEW, VIEW, 3), dtype=np.uint8),
            "position": spaces.MultiDiscrete([h, w]),
        }
    )


def render_scene(spec: EnvSpec, scene, position: np.ndarray) -> np.ndarray:
    """The full scene with the current view outlined (a panorama for the camera env)."""
    if spec.name == "camera":
        from ..scenes.camera import panorama_outline

        return panorama_outline(scene, (int(position[0]), int(position[1])))
    image = scene.image.copy()
    r, c = int(position[0]), int(position[1])
    cv2.rectangle(image, (c * VIEW, r * VIEW), ((c + 1) * VIEW - 1, (r + 1) * VIEW - 1), OUTLINE_RGB, 2)
    return image


class SearchEnv(gym.Env[ObsType, np.int64]):
    """Find the three targets in a procedurally generated scene, one 64×64 view at a time.

    ## Action Space
    `Discrete(5)`: `UP=0, DOWN=1, LEFT=2, RIGHT=3, INDICATE=4`. Moves shift the view by
    one cell; a move off the grid keeps the cell and still costs a step. The camera
    env's yaw axis (columns) wraps around. INDICATE marks every unfound target in the
    current cell as found.

    ## Observation Space
    `Dict(image=Box(0, 255, (64, 64, 3), uint8), position=MultiDiscrete([H, W]))`.

    ## Rewards
    `r = h - 0.01 + 0.005*d + 0.005*e`: h targets found by this step, d = 1 if the move
    shortened the distance to the nearest unfound target, e = 1 for a first visit.

    ## Episode End
    Terminated when every target is found; truncated after 1000 steps.

    ## Arguments
    `env` ("gaussian", "terrain", "camera"), `grid` (N or (H, W)), `train_levels` (N:
    plain seeds draw levels from [0, N)), `render_mode` ("rgb_array").
    `pool` (a `ScenePool` shared between envs of one process). `reset(options={"level": k})`
    plays level k exactly.

    ## Version History
    v0: the thesis environments as docs/RULES.md states them.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(
        self,
        env: str = "gaussian",
        grid: int | tuple[int, int] | None = None,
        train_levels: int | None = None,
        render_mode: str | None = None,
        pool=None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise SpecError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        self.spec_ = make_spec(env, grid)
        self.render_mode = render_mode
        self.engine = SearchEngine(self.spec_, 1, train_levels=train_levels, pool_capacity=4, pool=pool)
        self.observation_space = observation_space(self.spec_)
        self.action_space = spaces.Discrete(NUM_ACTIONS)
        self._last_obs: ObsType | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[ObsType, dict]:
        super().reset(seed=seed)
        level = (options or {}).get("level")
        if level is None:
            level = int(self.np_random.integers(0, self.engine.sampler.num_levels))
        image, position = self.engine.reset(levels=[level])
        return self._obs(image, position), self._info()

    def step(self, action) -> tuple[ObsType, float, bool, bool, dict]:
        if self.engine.slot[0] < 0:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self.engine.done[0]:
            raise gym.error.ResetNeeded("the episode has ended; call reset()")
        if not self.action_space.contains(action):
            raise SpecError(f"action must be an int in 0..{NUM_ACTIONS - 1}, got {action!r}")
        result = self.engine.step(np.array([int(action)], dtype=np.int64))
        obs = self._obs(result.image, result.position)
        return obs, float(result.reward[0]), bool(result.terminated[0]), bool(result.truncated[0]), self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return render_scene(self.spec_, self.engine.scene(0), self.engine.position[0])

    def _obs(self, image: np.ndarray, position: np.ndarray) -> ObsType:
        return {"image": image[0], "position": position[0]}

    def _info(self) -> dict:
        e = self.engine
        info = {"level": int(e.level[0]), "step": int(e.steps[0]), "found": int(e.found[0].sum())}
        if e.done[0]:  # targets are a secret until the episode is over
            info["target_cells"] = e.targets[0].copy()
        return info


class SearchVectorEnv(gym.vector.VectorEnv):
    """n episodes in one engine, with gymnasium 1.x next-step autoreset.

    The step after an episode ends resets that sub-env (its action is ignored) and
    returns reward 0, as `SyncVectorEnv` does, but with no Python loop over envs.
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        env: str = "gaussian",
        grid: int | tuple[int, int] | None = None,
        train_levels: int | None = None,
        pool_capacity: int | None = None,
        scene_reuse: float = 0.0,
    ):
        self.spec_ = make_spec(env, grid)
        self.num_envs = num_envs
        self.engine = SearchEngine(
            self.spec_, num_envs, train_levels=train_levels, pool_capacity=pool_capacity, scene_reuse=scene_reuse
        )
        self.single_observation_space = observation_space(self.spec_)
        self.single_action_space = spaces.Discrete(NUM_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self.engine.rng = self.engine.sampler.rng = np.random.default_rng(seed)
        levels = (options or {}).get("levels")
        image, position = self.engine.reset(levels=levels)
        self._needs_reset[:] = False
        return {"image": image, "position": position}, self._info()

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.int64).copy()
        restart = self._needs_reset.copy()
        actions[restart] = 0
        result = self.engine.step(actions)
        reward, terminated, truncated = result.reward, result.terminated, result.truncated
        image, position = result.image, result.position
        if restart.any():
            image[restart], position[restart] = (x[restart] for x in self.engine.reset(mask=restart))
            reward[restart], terminated[restart], truncated[restart] = 0.0, False, False
        self._needs_reset = terminated | truncated
        return {"image": image, "position": position}, reward, terminated, truncated, self._info()

    def _info(self) -> dict:
        e = self.engine
        return {"level": e.level.copy(), "step": e.steps.copy(), "found": e.found.sum(axis=1)}
