"""PPO: the real `vsearch train` entry point with a tiny budget, resume, seeding, pieces."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from vsearch_core.agents.checkpoint import load_checkpoint
from vsearch_core.agents.ppo import PPOConfig, RewardNormalizer, train, warm_start
from vsearch_core.cli import main

TIMING = {"sps", "rollout_sps", "rollout_s", "update_s"}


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
    done = _vsearch(*common, "--steps", "256", "--eval-episodes", "1")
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

    more = _vsearch(*common, "--steps", "512", "--resume", "--eval-episodes", "0")
    assert more.returncode == 0, more.stderr
    assert [int(r["global_step"]) for r in _rows(run)] == [256, 512]
    assert load_checkpoint(run / "agent.pt")["global_step"] == 512


def test_train_cli_errors_are_one_line(tmp_path, capsys):
    code = main(["train", "--env", "gaussian", "--agent", "temporal", "--num-envs", "3", "--num-minibatches", "2",
                 "--out", str(tmp_path / "x"), "--quiet"])
    assert code == 2 and "must divide" in capsys.readouterr().err
    code = main(["train", "--env", "gaussian", "--agent", "temporal", "--resume", "--out", str(tmp_path / "none")])
    assert code == 2 and "--resume" in capsys.readouterr().err


def _tiny(agent: str) -> PPOConfig:
    return PPOConfig(env="gaussian", agent=agent, num_envs=2, num_steps=16, num_minibatches=1, update_epochs=2,
                     total_timesteps=64, train_levels=4, seed=3)


@pytest.mark.parametrize("agent", ["temporal", "spatial"])
def test_same_seed_same_training(tmp_path, agent):
    a, _ = train(_tiny(agent), tmp_path / "a")
    b, _ = train(_tiny(agent), tmp_path / "b")
    for key, value in a.state_dict().items():
        assert torch.equal(value, b.state_dict()[key]), key
    strip = lambda rows: [{k: v for k, v in r.items() if k not in TIMING} for r in rows]  # noqa: E731
    assert strip(_rows(tmp_path / "a")) == strip(_rows(tmp_path / "b"))
    c, _ = train(PPOConfig(**{**_tiny(agent).__dict__, "seed": 4}), tmp_path / "c")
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
    from vsearch_core.agents.curves import plot_curves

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
    assert out.stat().st_size > 1000
    assert main(["plot", "curves", *map(str, runs), "--out", str(tmp_path / "cli.png"), "--metric", "episode_length"]) == 0
    assert (tmp_path / "cli.png").is_file()
