"""`vsearch campaign health`: a network whose memory gates sit flat is flagged, a fresh one is not."""

import json
import math
import subprocess
import sys

import pytest
import torch

from vsearch_core.agents.actor_critic import make_agent
from vsearch_core.agents.checkpoint import save_checkpoint
from vsearch_core.envs.specs import make_spec, validation_levels
from vsearch_core.research.health import SATURATED, health_report, measure

SPEC = make_spec("gaussian")
LEVELS = validation_levels(4)


def fresh(kind: str):
    torch.manual_seed(0)
    return make_agent(kind, SPEC.grid)


def numb(kind: str):
    """A fresh network whose encoder's last layer fires at +50 on every view: the LSTM's gate
    pre-activations reach hundreds, so every gate sits flat (the collapse seen in
    campaign/gaussian_temporal_s21, whose features grew from 0.6 to 17)."""
    agent = fresh(kind)
    with torch.no_grad():
        agent.encoder.fc[0].bias.fill_(50.0)
    return agent


def test_a_fresh_temporal_network_is_not_saturated_and_plays_uniformly():
    h = measure(fresh("temporal"), SPEC, LEVELS, steps=8)
    assert h.saturation < 0.05 and not h.saturated
    assert h.entropy == pytest.approx(math.log(5), abs=1e-3)  # the actor starts at std 0.01: near-uniform
    assert 0 < h.live_units <= 1 and h.feature_mean > 0


def test_huge_encoder_features_saturate_the_lstm_and_are_flagged():
    h = measure(numb("temporal"), SPEC, LEVELS, steps=8)
    assert h.feature_mean > 40
    assert h.saturation >= SATURATED and h.saturated


def test_spatial_saturation_is_the_share_of_flat_write_units():
    agent = fresh("spatial")
    h = measure(agent, SPEC, LEVELS, steps=8)
    assert 0 <= h.saturation < SATURATED
    with torch.no_grad():  # the write MLP's last layer pushed far out: tanh(±big) everywhere
        last = [m for m in agent.core.write.modules() if isinstance(m, torch.nn.Linear)][-1]
        last.bias.copy_(torch.where(torch.arange(last.bias.numel()) % 2 == 0, 40.0, -40.0))
    assert measure(agent, SPEC, LEVELS, steps=8).saturated


def test_the_same_seed_measures_the_same_numbers():
    a = measure(fresh("temporal"), SPEC, LEVELS, steps=8, seed=3)
    b = measure(fresh("temporal"), SPEC, LEVELS, steps=8, seed=3)
    assert a == b


def test_report_reads_run_directories_and_adds_an_untrained_baseline(tmp_path):
    run = tmp_path / "run"
    save_checkpoint(run / "best.pt", numb("temporal"), env="gaussian", train_levels=None, config={}, global_step=2048)
    reports = health_report([run], episodes=2, steps=4)
    assert [r.source for r in reports] == [str(run / "best.pt"), "untrained gaussian temporal 10x10"]
    assert reports[0].saturated and reports[0].global_step == 2048
    assert not reports[1].saturated and reports[1].global_step is None


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "vsearch_core.cli", "campaign", "health", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_cli_prints_json_and_refuses_bad_paths_in_one_line(tmp_path):
    path = save_checkpoint(tmp_path / "agent.pt", numb("temporal"), env="gaussian", train_levels=None, config={},
                           global_step=4096)
    out = _cli(path, "--episodes", 2, "--steps", 4, "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["saturated_at"] == SATURATED
    assert [f["saturated"] for f in doc["files"]] == [True, False]

    (tmp_path / "corrupt.pt").write_bytes(b"not a checkpoint")
    (tmp_path / "empty").mkdir()
    for bad, says in [(tmp_path / "corrupt.pt", "corrupt"), (tmp_path / "empty", "campaign restore"),
                      (tmp_path / "missing.pt", "no weights file")]:
        out = _cli(bad)
        assert out.returncode == 2 and says in out.stderr and "Traceback" not in out.stderr, out.stderr
    for flag, value in [("--steps", 0), ("--episodes", 0), ("--episodes", 1_000_000), ("--steps", 10**9)]:
        out = _cli(path, flag, value)
        assert out.returncode == 2 and "--episodes must be 1..1000 and --steps 1..1000" in out.stderr, out.stderr


def test_measuring_during_training_keeps_the_mode_and_a_kept_engine_gives_the_same_numbers():
    from vsearch_core.engine import SearchEngine

    agent = fresh("spatial").train()
    engine = SearchEngine(SPEC, len(LEVELS), pool_capacity=len(LEVELS) + 1)
    first = measure(agent, SPEC, LEVELS, steps=8, engine=engine)
    assert agent.training, "the trainer's agent must stay in train mode"
    assert measure(agent, SPEC, LEVELS, steps=8, engine=engine) == first == measure(agent, SPEC, LEVELS, steps=8)


def test_campaign_status_shows_the_last_validations_saturation():
    from vsearch_core.research.cli import _flat_text

    assert _flat_text({}) == "-" and _flat_text({"health_saturation": math.nan}) == "-"
    assert _flat_text({"health_saturation": 0.41}) == "41%"
    assert _flat_text({"health_saturation": SATURATED}) == "90%!"
