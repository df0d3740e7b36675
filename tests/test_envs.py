"""The gymnasium faces: check_env on every id, determinism, info secrecy, vector env."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vsearch_core  # noqa: F401  (registers the ids)
from vsearch_core.engine import SearchEngine
from vsearch_core.envs import REGISTERED, SearchVectorEnv, make_spec

IDS = list(REGISTERED)


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_with_warnings_as_errors(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, render_mode="rgb_array")
        check_env(env.unwrapped, skip_render_check=False)
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3
        env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout(env_id):
    def rollout():
        env = gym.make(env_id)
        obs, info = env.reset(seed=123)
        env.action_space.seed(5)
        frames = [obs["image"].copy()]
        for _ in range(30):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            frames.append(obs["image"].copy())
            if term or trunc:
                break
        return np.stack(frames), info["level"]

    a, la = rollout()
    b, lb = rollout()
    assert la == lb and np.array_equal(a, b)


def test_level_option_plays_that_level_and_info_hides_targets():
    env = gym.make("vsearch/Gaussian-v0")
    obs, info = env.reset(options={"level": 1_000_000_000})
    assert info["level"] == 1_000_000_000 and info["step"] == 0 and info["found"] == 0
    assert "target_cells" not in info
    scene = make_spec("gaussian").generate(1_000_000_000)
    assert np.array_equal(obs["image"], scene.views[tuple(scene.start)])
    for _ in range(1000):
        obs, r, term, trunc, info = env.step(0)
        if term or trunc:
            break
    assert trunc and "target_cells" in info
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)


def test_plain_seed_draws_training_levels_only():
    env = gym.make("vsearch/Gaussian-v0", train_levels=50)
    for s in range(10):
        _, info = env.reset(seed=s)
        assert 0 <= info["level"] < 50


def test_scene_bytes_identical_across_engine_env_and_fresh_process():
    level = 1_000_000_007
    env = gym.make("vsearch/Terrain-v0")
    obs, _ = env.reset(options={"level": level})
    eng = SearchEngine(make_spec("terrain"), 1)
    img, _ = eng.reset(levels=[level])
    assert np.array_equal(obs["image"], img[0])
    code = (
        "import hashlib,sys; from vsearch_core.envs import make_spec;"
        f"s=make_spec('terrain').generate({level}); sys.stdout.write(hashlib.sha256(s.views.tobytes()).hexdigest())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    import hashlib

    assert out == hashlib.sha256(eng.scene(0).views.tobytes()).hexdigest()


def test_vector_env_next_step_autoreset():
    venv = SearchVectorEnv(2, env="gaussian")
    obs, info = venv.reset(seed=0)
    assert obs["image"].shape == (2, 64, 64, 3)
    venv.engine.targets[0] = venv.engine.position[0]  # episode 0 ends on its first INDICATE
    obs, r, term, trunc, info = venv.step(np.array([4, 0]))
    assert term[0] and not term[1]
    obs, r, term, trunc, info = venv.step(np.array([4, 0]))  # the autoreset step
    assert r[0] == 0.0 and not term[0] and info["step"][0] == 0 and info["step"][1] == 2


def test_make_vec_uses_the_engine():
    venv = gym.make_vec("vsearch/Gaussian-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=1)
    assert obs["position"].shape == (3, 2)
    venv.step(np.zeros(3, dtype=np.int64))
