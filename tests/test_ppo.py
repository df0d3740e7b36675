"""PPO: the real `vsearch train` entry point with a tiny budget, resume, seeding, pieces."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from vsearch_core.agents.checkpoint import load_checkpoint
from vsearch_core.agents.ppo import PPOConfig, RewardNormalizer, train, warm_start
from vsearch_core.cli import main

TIMING = {"sps", "rollout_sps", "rollout_s", "update_s", "wall_s"}


def _vsearch(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "vsearch_core.cli", *args], capture_output=True, text=True, timeout=timeout, env=env)


def _rows(run_dir) -> list[dict]:
    with (run_dir / "progress.csv").open() as f:
        return list(csv.DictReader(f))


def test_train_cli_smoke_then_resume(tmp_path):
    run = tmp_path / "run"
    common = ["train", "--env", "gaussian", "--agent", "spatial", "--num-envs", "4", "--num-steps", "64",
              "--num-minibatches", "2", "--update-epochs", "1", "--out", str(run), "--quiet"]
    done = _vsearch(*common, "--steps", "256", "--test-episodes", "1")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["global_step"] == 256 and summary["test"]["episodes"] == 1
    for name in ("config.json", "progress.csv", "checkpoint.pt", "agent.pt", "eval.json"):
        assert (run / name).is_file(), name
    assert list((run / "tb").iterdir()), "TensorBoard events are written"
    rows = _rows(run)
    assert [int(r["global_step"]) for r in rows] == [256]
    ckpt = load_checkpoint(run / "checkpoint.pt")
    assert ckpt["env"] == "gaussian" and ckpt["grid"] == [10, 10] and ckpt["training"]["iteration"] == 1
    assert ckpt["config"]["num_envs"] == 4 and ckpt["arch"] == {"channels": 32, "read_position": True}

    more = _vsearch(*common, "--steps", "512", "--resume")
    assert more.returncode == 0, more.stderr
    assert [int(r["global_step"]) for r in _rows(run)] == [256, 512]
    assert load_checkpoint(run / "agent.pt")["global_step"] == 512
    assert "test" not in json.loads(more.stdout.strip().splitlines()[-1]), "no test levels unless asked"


RECIPE = """
[config]
env = "gaussian"
agent = "temporal"
num_envs = 4
num_steps = 32
num_minibatches = 2
update_epochs = 1
learning_rate = 1e-4
gamma = 0.97

[departures]
learning_rate = "a test's reason"
"""


def test_train_from_a_recipe_keeps_its_settings_and_skips_the_test_levels(tmp_path):
    recipe = tmp_path / "row.toml"
    recipe.write_text(RECIPE)
    run = tmp_path / "run"
    done = _vsearch("train", "--env", "gaussian", "--agent", "temporal", "--recipe", str(recipe), "--seed", "7",
                    "--steps", "128", "--out", str(run), "--quiet")
    assert done.returncode == 0, done.stderr
    config = json.loads((run / "config.json").read_text())
    assert (config["num_steps"], config["learning_rate"], config["gamma"], config["seed"]) == (32, 1e-4, 0.97, 7)
    assert config["total_timesteps"] == 128 and config["recipe"] == str(recipe), "a flag overrides the recipe"
    assert "test" not in json.loads(done.stdout.strip().splitlines()[-1]) and not (run / "eval.json").exists()


@pytest.mark.parametrize("text, message", [
    ("[config]\nnum_stepz = 3\n", "num_stepz, which are not PPO settings"),
    ("[config]\nnum_steps = 3\n[departures]\ngamma = 'x'\n", "explains departures it does not make: gamma"),
    ("num_steps = 3\n", "no [config] table"),
    ("[config\n", "not valid TOML"),
    ("[config]\nagent = 'spatial'\n", "trains agent 'spatial', not 'temporal'"),
])
def test_a_bad_recipe_is_refused_in_one_line(tmp_path, capsys, text, message):
    recipe = tmp_path / "row.toml"
    recipe.write_text(text)
    code = main(["train", "--env", "gaussian", "--agent", "temporal", "--recipe", str(recipe), "--out", str(tmp_path / "r")])
    assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_the_committed_recipes_parse():
    from pathlib import Path

    from vsearch_core.research.cli import load_recipe

    recipes = sorted((Path(__file__).resolve().parents[1] / "campaign" / "recipes").glob("*.toml"))
    assert recipes
    for path in recipes:
        config = PPOConfig.from_dict(load_recipe(path))
        config.check()
        assert path.stem == f"{config.env}_{config.agent}"


def test_train_cli_errors_are_one_line(tmp_path, capsys):
    code = main(["train", "--env", "gaussian", "--agent", "temporal", "--num-envs", "3", "--num-minibatches", "2",
                 "--out", str(tmp_path / "x"), "--quiet"])
    assert code == 2 and "must divide" in capsys.readouterr().err
    code = main(["train", "--env", "gaussian", "--agent", "temporal", "--resume", "--out", str(tmp_path / "none")])
    assert code == 2 and "--resume" in capsys.readouterr().err
    # a fresh start into a run that is already there (a record without its checkpoint, say) refuses
    record = tmp_path / "record"
    record.mkdir()
    (record / "config.json").write_text("{}")
    (record / "progress.csv").write_text("global_step\n16\n")
    code = main(["train", "--env", "gaussian", "--agent", "temporal", "--out", str(record), "--quiet"])
    assert code == 2 and "already holds a training run" in capsys.readouterr().err
    assert (record / "progress.csv").read_text() == "global_step\n16\n" and (record / "config.json").read_text() == "{}"


def _tiny(agent: str) -> PPOConfig:
    return PPOConfig(env="gaussian", agent=agent, num_envs=2, num_steps=16, num_minibatches=1, update_epochs=2,
                     total_timesteps=64, train_levels=4, seed=3)


@pytest.mark.parametrize("agent", ["temporal", "spatial"])
def test_same_seed_same_training(tmp_path, agent):
    a, *_ = train(_tiny(agent), tmp_path / "a")
    b, *_ = train(_tiny(agent), tmp_path / "b")
    for key, value in a.state_dict().items():
        assert torch.equal(value, b.state_dict()[key]), key
    strip = lambda rows: [{k: v for k, v in r.items() if k not in TIMING} for r in rows]  # noqa: E731
    assert strip(_rows(tmp_path / "a")) == strip(_rows(tmp_path / "b"))
    c, *_ = train(PPOConfig(**{**_tiny(agent).__dict__, "seed": 4}), tmp_path / "c")
    assert not torch.equal(a.actor.weight, c.actor.weight)


def test_warm_start_copies_fitting_tensors(tmp_path):
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.checkpoint import save_checkpoint

    source = make_agent("spatial", (10, 10))
    path = save_checkpoint(tmp_path / "s.pt", source, env="gaussian", train_levels=None, config={}, global_step=0)
    target = make_agent("spatial", (10, 20))  # the camera grid: read FC and position MLP differ
    copied = warm_start(target, path)
    assert "encoder.fc.0.weight" in copied and "core.position.0.weight" not in copied
    assert torch.equal(target.encoder.fc[0].weight, source.encoder.fc[0].weight)


def test_reward_normalizer_tracks_discounted_return():
    norm = RewardNormalizer(num_envs=2, gamma=0.9)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        out = norm(rng.normal(0, 5, 2), np.zeros(2, dtype=bool))
    # the discounted return of N(0, 25) rewards has variance 25 / (1 - 0.81)
    assert norm.var == pytest.approx(25 / 0.19, rel=0.2)
    assert np.all(np.abs(out) < 10)
    norm(np.ones(2), np.array([True, False]))
    assert norm.returns[0] == 0.0 and norm.returns[1] != 0.0


def test_plot_curves_mean_and_std(tmp_path):
    from plots import check_figure, trend

    from vsearch_core.experiments.curves import plot_curves

    runs = []
    for seed in (1, 2):
        run = tmp_path / f"run{seed}"
        run.mkdir()
        (run / "config.json").write_text(json.dumps({"env": "gaussian", "agent": "spatial"}))
        with (run / "progress.csv").open("w") as f:
            f.write("global_step,episode_return,episode_length,success\n")
            for i in range(1, 6):
                f.write(f"{i * 100},{i * seed},{500 - i * 50},1.0\n")
        runs.append(run)
    out = plot_curves(runs, tmp_path / "curves.png")
    # a 6x4 inch figure at 120 dpi whose blue mean line climbs with the return
    assert trend(check_figure(out, size=(6, 4), dpi=120, colours=("blue",)), "blue") > 20
    assert main(["plot", "curves", *map(str, runs), "--out", str(tmp_path / "cli.png"), "--metric", "episode_length"]) == 0
    assert trend(check_figure(tmp_path / "cli.png", size=(6, 4), dpi=120, colours=("blue",)), "blue") < -20  # lengths fall


def _strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def _csv(path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("agent", ["temporal", "spatial"])
def test_interrupted_and_resumed_run_equals_an_uninterrupted_one(tmp_path, agent):
    """Episodes in flight, recurrent state, optimiser, normaliser, RNGs and the pool all carry over."""
    import os
    import signal

    config = PPOConfig(env="gaussian", agent=agent, num_envs=4, num_steps=8, num_minibatches=2, update_epochs=1,
                       total_timesteps=6 * 32, train_levels=6, scene_reuse=0.5, pool_capacity=8, seed=5,
                       validate_every=64, validation_episodes=2)
    straight = train(config, tmp_path / "straight")
    assert not straight.interrupted

    def stop_at_third(stats: dict) -> None:
        if stats["iteration"] == 3:
            os.kill(os.getpid(), signal.SIGTERM)  # caught: the run stops after its next iteration

    first = train(config, tmp_path / "parts", on_iteration=stop_at_third)
    assert first.interrupted and not (tmp_path / "parts" / "agent.pt").exists()
    ckpt = load_checkpoint(tmp_path / "parts" / "checkpoint.pt")
    assert ckpt["training"]["iteration"] == 4
    assert ckpt["training"]["engine"]["steps"].max() > 0, "episodes were in flight at the checkpoint"
    second = train(config, tmp_path / "parts", resume=True)
    assert not second.interrupted

    for key, value in straight.agent.state_dict().items():
        assert torch.equal(value, second.agent.state_dict()[key]), key
    for name in ("progress.csv", "validation.csv"):
        assert _strip(_csv(tmp_path / "straight" / name)) == _strip(_csv(tmp_path / "parts" / name)), name
    assert len(_csv(tmp_path / "parts" / "validation.csv")) == 3
    # each validation also logs the memory's health (vsearch campaign health's figures), identically on resume
    health = _csv(tmp_path / "parts" / "validation.csv")[-1]
    assert 0 <= float(health["health_saturation"]) <= 1 and 0 < float(health["health_live_units"]) <= 1
    assert 0 < float(health["health_entropy"]) <= math.log(5) + 1e-6 and float(health["health_feature_mean"]) > 0
    assert (tmp_path / "parts" / "best.pt").is_file()
    # pieces.csv: one row per start, at the step it started from, with the arithmetic it ran
    pieces = _csv(tmp_path / "parts" / "pieces.csv")
    assert [(int(r["iteration"]), int(r["global_step"])) for r in pieces] == [(0, 0), (4, 4 * config.batch_size)]
    assert len(_csv(tmp_path / "straight" / "pieces.csv")) == 1
    assert {r["encoder_runs"] for r in pieces} <= {"float32", "bfloat16"} and all(r["cpu"] and r["torch"] for r in pieces)


def test_training_runs_float32_even_where_bf16_is_native(tmp_path, monkeypatch):
    """A run's pieces land on CPUs drawn by chance, so `bf16=True` trains float32 on each: on a CPU with
    native bf16 the weights equal those of the same run without bf16; only the benchmark's opt-in rounds."""
    from vsearch_core.agents import encoder

    monkeypatch.setattr(encoder, "native_bf16", lambda _device: True)  # as on an AVX-512 BF16 or AMX CPU
    base = _tiny("temporal").__dict__
    plain = train(PPOConfig(**{**base, "total_timesteps": 64}), tmp_path / "plain")
    half = train(PPOConfig(**{**base, "total_timesteps": 64, "bf16": True}), tmp_path / "half")
    rounded = train(PPOConfig(**{**base, "total_timesteps": 64, "bf16": True}), tmp_path / "rounded", bf16_where_native=True)
    weights = [run.agent.state_dict() for run in (plain, half, rounded)]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert not all(torch.equal(weights[0][k], weights[2][k]) for k in weights[0])
    assert [r["encoder_runs"] for r in _csv(tmp_path / "half" / "pieces.csv")] == ["float32"]
    assert [r["encoder_runs"] for r in _csv(tmp_path / "rounded" / "pieces.csv")] == ["bfloat16"]


def test_learning_rate_schedule_is_fixed_by_the_first_budget(tmp_path):
    constant = train(PPOConfig(**{**_tiny("temporal").__dict__}), tmp_path / "c")
    assert {float(r["learning_rate"]) for r in _rows(tmp_path / "c")} == {5e-4}
    assert constant.stats["learning_rate"] == 5e-4

    annealed = PPOConfig(**{**_tiny("temporal").__dict__, "anneal_lr": True, "total_timesteps": 4 * 32})
    train(annealed, tmp_path / "a")
    train(PPOConfig(**{**annealed.__dict__, "total_timesteps": 6 * 32}), tmp_path / "a", resume=True)
    lrs = [float(r["learning_rate"]) for r in _rows(tmp_path / "a")]
    # 1 - i/4 for i = 0..5, clamped at 0: the resume to a larger budget does not restart it
    assert lrs == pytest.approx([5e-4 * max(0.0, 1 - i / 4) for i in range(6)])


def test_validation_levels_are_apart_from_training_and_test_levels():
    from vsearch_core.engine import LevelSampler
    from vsearch_core.envs.specs import TEST_LEVEL_START, VALIDATION_LEVEL_START, test_levels, validation_levels

    val = validation_levels()
    assert len(val) == 100 and not set(val) & set(test_levels())
    assert min(val) == VALIDATION_LEVEL_START and max(val) < TEST_LEVEL_START
    assert LevelSampler(None, np.random.default_rng(0)).num_levels == VALIDATION_LEVEL_START
    with pytest.raises(Exception, match="training-set size"):
        LevelSampler(VALIDATION_LEVEL_START + 1, np.random.default_rng(0))


def test_sigterm_checkpoints_and_the_cli_resumes(tmp_path):
    import signal
    import time

    run = tmp_path / "run"
    common = ["train", "--env", "gaussian", "--agent", "temporal", "--num-envs", "4", "--num-steps", "16",
              "--num-minibatches", "2", "--update-epochs", "1", "--out", str(run), "--quiet", "--eval-episodes", "0"]
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "vsearch_core.cli", *common, "--steps", "10000000"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.time() + 90
    while time.time() < deadline and not ((run / "progress.csv").is_file() and len(_rows(run)) >= 2):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err and json.loads(out.strip().splitlines()[-1])["interrupted"] is True
    step = load_checkpoint(run / "checkpoint.pt")["global_step"]
    assert step == int(_rows(run)[-1]["global_step"])
    more = _vsearch(*common, "--steps", str(step + 64), "--resume")
    assert more.returncode == 0, more.stderr
    assert int(_rows(run)[-1]["global_step"]) == step + 64


def test_config_takes_the_grid_in_every_shape_the_cli_gives():
    """`--grid` is N or HxW everywhere; train stores a square one as N and [H, W] round-trips through JSON."""
    from dataclasses import asdict

    from vsearch_core.envs.specs import make_spec

    assert PPOConfig(grid=(5, 5)).grid == 5 and PPOConfig(grid=[4, 6]).grid == (4, 6)
    saved = json.loads(json.dumps(asdict(PPOConfig(grid=(4, 6)))))  # as config.json stores it
    again = PPOConfig.from_dict(saved)
    assert again.grid == (4, 6) and make_spec("gaussian", again.grid).grid == (4, 6)


def test_gae_stops_at_a_termination_and_a_truncated_step_keeps_its_bootstrap():
    """Two envs, three steps, gamma = lambda = 0.5 (so gamma * lambda = 0.25), worked by hand.

    Env 0 terminates at step 1: step 0 looks one step ahead only, step 2 bootstraps from
    next_value. Env 1 is truncated at step 0: its reward, 2, is 0 plus gamma * V(final obs) = 0.5 * 4,
    as `Rollout.collect` writes it, and the fresh episode's values (step 1 on) do not flow back.
    """
    from vsearch_core.agents.ppo import compute_gae

    rewards = torch.tensor([[1.0, 2.0], [0.0, 1.0], [2.0, 0.0]])
    values = torch.tensor([[0.5, 1.0], [1.0, 2.0], [1.0, 2.0]])
    dones = torch.tensor([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    next_value = torch.tensor([2.0, 0.0])
    advantages, returns = compute_gae(rewards, values, dones, next_value, gamma=0.5, gae_lambda=0.5)
    # env 0: t2: 2 + 0.5*2 - 1 = 2; t1: 0 - 1 = -1 (done: nothing after it); t0: (1 + 0.5*1 - 0.5) + 0.25*(-1) = 0.75
    # env 1: t2: 0 + 0 - 2 = -2; t1: (1 + 0.5*2 - 2) + 0.25*(-2) = -0.5; t0: 2 - 1 = 1 (done: the bootstrap alone)
    torch.testing.assert_close(advantages, torch.tensor([[0.75, 1.0], [-1.0, -0.5], [2.0, -2.0]]))
    torch.testing.assert_close(returns, advantages + values)
    torch.testing.assert_close(returns[0], torch.tensor([1.25, 2.0]))


def _one_rollout(config: PPOConfig):
    """A real rollout of a tiny run, and what `update` needs to learn from it."""
    from vsearch_core.agents.actor_critic import make_agent
    from vsearch_core.agents.ppo import RewardNormalizer, Rollout, Storage, compute_gae
    from vsearch_core.engine import SearchEngine
    from vsearch_core.envs.specs import make_spec

    torch.manual_seed(config.seed)
    spec = make_spec(config.env)
    agent = make_agent(config.agent, spec.grid, **config.arch())
    engine = SearchEngine(spec, config.num_envs, train_levels=config.train_levels, seed=config.seed)
    rollout = Rollout(config, spec, engine, agent, RewardNormalizer(config.num_envs, config.gamma), torch.device("cpu"), None)
    storage = Storage(config.num_steps, config.num_envs, torch.device("cpu"))
    rollout.collect(storage)
    advantages, returns = compute_gae(storage.rewards, storage.values, storage.dones, rollout.next_value(),
                                      config.gamma, config.gae_lambda)
    return agent, storage, advantages, returns


def test_target_kl_ends_an_update_before_the_step_of_the_minibatch_that_exceeds_it():
    """A learning rate of 0.05 throws the policy far in one step: the next minibatch's KL is over the
    bound, so its step is never taken, and the update reports that KL and the one step it took."""
    from vsearch_core.agents.ppo import update

    base = dict(env="gaussian", agent="temporal", num_envs=4, num_steps=16, num_minibatches=2, update_epochs=2,
                total_timesteps=64, train_levels=4, seed=5)
    for target_kl, expected_steps in ((None, 4), (0.01, 1)):
        config = PPOConfig(**base, target_kl=target_kl)
        agent, storage, advantages, returns = _one_rollout(config)
        optimizer = torch.optim.Adam(agent.parameters(), lr=0.05, eps=1e-5)
        taken = []
        optimizer.register_step_post_hook(lambda *_, taken=taken: taken.append(1))
        stats = update(config, agent, optimizer, storage, advantages, returns)
        assert stats.minibatch_steps == len(taken) == expected_steps
        if target_kl is not None:
            assert stats.approx_kl > target_kl  # the KL that ended it, read before its step
