"""The agents: shapes, memory resets, the spatial write rule, checkpoints and shipped policies."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from vsearch_core.agents.actor_critic import make_agent
from vsearch_core.agents.checkpoint import agent_from_checkpoint, load_checkpoint, save_checkpoint
from vsearch_core.agents.policy import load_policy, make_trained_policy, shipped_path
from vsearch_core.engine import SearchEngine
from vsearch_core.envs.specs import SpecError, make_spec
from vsearch_core.evaluation import evaluate, play_episodes

GRID = (10, 10)
# untrained agents wander for the full 1000 steps; a short cap keeps these tests fast
SHORT = dataclasses.replace(make_spec("gaussian"), max_steps=40)


def _obs(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    image = torch.randint(0, 256, (n, 64, 64, 3), dtype=torch.uint8, generator=g)
    position = torch.randint(0, 10, (n, 2), generator=g)
    return image, position


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.mark.parametrize("kind", ["temporal", "spatial"])
def test_shapes_and_state_reset(kind):
    agent = make_agent(kind, GRID)
    n = 3
    state = agent.initial_state(n)
    no_start = torch.zeros(n, dtype=torch.bool)
    logits, value, state = agent(_obs(n, 1), state, torch.ones(n, dtype=torch.bool))
    assert logits.shape == (n, 5) and value.shape == (n,)
    logits, value, state = agent(_obs(n, 2), state, no_start)
    expected = (n, 128) if kind == "temporal" else (n, 32, *GRID)
    assert all(s.shape[0] == n for s in state) and state[0].shape == expected

    # an episode start wipes the memory: env 0 then acts exactly as from a fresh state
    start = torch.tensor([True, False, False])
    obs = _obs(n, 3)
    reset_logits, _, _ = agent(obs, state, start)
    fresh_logits, _, _ = agent(obs, agent.initial_state(n), torch.ones(n, dtype=torch.bool))
    carried_logits, _, _ = agent(obs, state, no_start)
    assert torch.allclose(reset_logits[0], fresh_logits[0])
    assert torch.allclose(reset_logits[1:], carried_logits[1:])
    assert not torch.allclose(reset_logits[1], fresh_logits[1])


@pytest.mark.parametrize("kind", ["temporal", "spatial"])
def test_sequence_equals_step_by_step(kind):
    agent = make_agent(kind, GRID)
    t, n = 5, 2
    images = torch.randint(0, 256, (t, n, 64, 64, 3), dtype=torch.uint8)
    positions = torch.randint(0, 10, (t, n, 2))
    starts = torch.zeros(t, n, dtype=torch.bool)
    starts[0] = True
    starts[3, 1] = True
    seq_logits, seq_values, _ = agent.forward_sequence(images, positions, starts, agent.initial_state(n))
    state = agent.initial_state(n)
    for i in range(t):
        logits, value, state = agent((images[i], positions[i]), state, starts[i])
        assert torch.allclose(logits, seq_logits[i], atol=1e-5)
        assert torch.allclose(value, seq_values[i], atol=1e-5)


def test_spatial_map_writes_only_the_current_cell():
    agent = make_agent("spatial", GRID, channels=8)
    n = 2
    state = agent.initial_state(n)
    starts = torch.ones(n, dtype=torch.bool)
    for k in range(4):  # fill a few cells first so that the check sees non-zero neighbours
        _, _, state = agent(_obs(n, 10 + k), state, starts)
        starts = torch.zeros(n, dtype=torch.bool)
    before = state[0].clone()
    image, position = _obs(n, 99)
    _, _, (after,) = agent((image, position), state, starts)
    changed = (after != before).any(dim=1)  # [N, H, W]
    for i in range(n):
        r, c = position[i].tolist()
        expected = torch.zeros(GRID, dtype=torch.bool)
        expected[r, c] = True
        assert torch.equal(changed[i], expected)
    # the written vector is ω, the middle part of h
    y = agent.encoder(image)
    h, _ = agent.core.step(y, position, (before,), starts)
    omega = h[:, 64 : 64 + 8]
    rows = torch.arange(n)
    assert torch.allclose(after[rows, :, position[:, 0], position[:, 1]], omega, atol=1e-6)


def test_policy_head_is_initialised_small():
    agent = make_agent("temporal", GRID)
    # orthogonal with gain 0.01, the CleanRL "std=0.01" policy output layer
    assert torch.allclose(torch.linalg.svdvals(agent.actor.weight), torch.full((5,), 0.01), rtol=1e-4)


def _save(tmp_path, kind="spatial", env="gaussian", grid=GRID):
    agent = make_agent(kind, grid)
    path = save_checkpoint(tmp_path / f"{env}_{kind}.pt", agent, env=env, train_levels=None, config={"seed": 1}, global_step=7)
    return agent, path


def test_checkpoint_round_trip_and_plays(tmp_path):
    agent, path = _save(tmp_path)
    ckpt = load_checkpoint(path)
    assert (ckpt["env"], ckpt["grid"], ckpt["kind"], ckpt["global_step"]) == ("gaussian", [10, 10], "spatial", 7)
    assert ckpt["arch"] == {} and ckpt["version"] == 1
    loaded = agent_from_checkpoint(ckpt)
    for k, v in agent.state_dict().items():
        assert torch.equal(v, loaded.state_dict()[k])
    policy = load_policy(str(path), make_spec("gaussian"))
    result = evaluate(SHORT, policy, episodes=2, runs=1, record_memory=True)
    record = result.records[0][0]
    assert record.memory is not None and record.memory.shape == (record.steps + 1, 32, 10, 10)


def test_float16_checkpoint_loads(tmp_path):
    agent = make_agent("temporal", GRID)
    path = save_checkpoint(tmp_path / "half.pt", agent, env="gaussian", train_levels=None, config={}, global_step=0, dtype=torch.float16)
    loaded = agent_from_checkpoint(load_checkpoint(path))
    assert all(v.dtype == torch.float32 for v in loaded.state_dict().values() if v.is_floating_point())


def test_bad_checkpoints_give_clear_errors(tmp_path):
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint at all")
    with pytest.raises(SpecError, match="corrupt"):
        load_policy(str(corrupt), make_spec("gaussian"))
    truncated = tmp_path / "truncated.pt"
    _, good = _save(tmp_path)
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(SpecError, match="corrupt"):
        load_policy(str(truncated), make_spec("gaussian"))
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(SpecError, match="not a vsearch"):
        load_policy(str(other), make_spec("gaussian"))
    with pytest.raises(SpecError, match="trained on gaussian 10x10, not terrain"):
        load_policy(str(good), make_spec("terrain"))
    with pytest.raises(SpecError, match="--grid 10x10"):
        load_policy(str(good), make_spec("gaussian", 15))
    with pytest.raises(SpecError, match="does not exist"):
        load_policy(str(tmp_path / "missing.pt"), make_spec("gaussian"))


def test_trained_policy_sampling_is_seeded_and_deterministic_mode_is_greedy():
    spec = SHORT
    agent = make_agent("temporal", GRID)
    a = evaluate(spec, make_trained_policy(agent, "a"), episodes=2, runs=1, seed=5).records[0]
    b = evaluate(spec, make_trained_policy(agent, "b"), episodes=2, runs=1, seed=5).records[0]
    assert [r.actions for r in a] == [r.actions for r in b]
    policy = make_trained_policy(agent, "d", deterministic=True)
    assert not hasattr(make_trained_policy(agent, "t"), "memory")
    d = evaluate(spec, policy, episodes=1, runs=2)
    assert d.records[0][0].actions == d.records[1][0].actions


SHIPPED = [(env, kind) for env in ("gaussian", "terrain", "camera") for kind in ("temporal", "spatial")]


@pytest.mark.parametrize("env,kind", SHIPPED)
def test_shipped_policy_evaluates(env, kind):
    # a missing shipped policy is a broken package, not a reason to skip
    assert shipped_path(env, kind).is_file(), f"no shipped {env} {kind} policy at {shipped_path(env, kind)}"
    from vsearch_core.policies import make_policy

    spec = dataclasses.replace(make_spec(env), max_steps=100)  # a weak policy may wander for all 1000 steps
    policy = make_policy(kind, spec)
    ckpt = load_checkpoint(shipped_path(env, kind))
    assert "training" not in ckpt and shipped_path(env, kind).stat().st_size < 5_000_000
    levels = [1_000_000_000 + i for i in range(4)]
    played = evaluate(spec, policy, levels=levels, runs=1).records[0]
    walked = evaluate(spec, make_policy("random", spec, seed=0), levels=levels, runs=1).records[0]
    assert [r.level for r in played] == levels
    # a trained searcher, not a wanderer: it finds more targets in 100 steps than a random walk
    # on the same levels and clears at least one of them (each shipped policy clears two to four)
    found = sum(len(r.found_steps) for r in played)
    assert found > sum(len(r.found_steps) for r in walked) and any(r.success for r in played), found


def _force_bf16(monkeypatch, native: bool) -> None:
    from vsearch_core.agents import encoder

    monkeypatch.setattr(encoder, "native_bf16", lambda _device: native)


@pytest.mark.parametrize("kind", ["temporal", "spatial"])
def test_bf16_autocast_keeps_float32_outputs_close(kind, monkeypatch):
    _force_bf16(monkeypatch, True)  # the autocast path, even on a CPU that would skip it
    torch.manual_seed(0)
    full = make_agent(kind, GRID)
    torch.manual_seed(0)
    half = make_agent(kind, GRID, bf16=True)
    obs, start = _obs(4, 5), torch.ones(4, dtype=torch.bool)
    logits, value, state = full(obs, full.initial_state(4), start)
    logits16, value16, state16 = half(obs, half.initial_state(4), start)
    assert logits16.dtype == value16.dtype == state16[0].dtype == torch.float32
    assert torch.allclose(logits, logits16, atol=1e-3) and torch.allclose(value, value16, atol=0.1)
    assert not torch.equal(logits, logits16)  # bf16 rounding really happened


@pytest.mark.parametrize("kind", ["temporal", "spatial"])
def test_bf16_is_float32_where_the_hardware_would_emulate_it(kind, monkeypatch):
    """On a CPU without AVX-512 BF16 or AMX, emulated bf16 is ~10x slower, so bf16=True runs float32."""
    _force_bf16(monkeypatch, False)
    torch.manual_seed(0)
    full = make_agent(kind, GRID)
    torch.manual_seed(0)
    half = make_agent(kind, GRID, bf16=True)
    obs, start = _obs(4, 5), torch.ones(4, dtype=torch.bool)
    assert torch.equal(full(obs, full.initial_state(4), start)[0], half(obs, half.initial_state(4), start)[0])


@pytest.mark.parametrize("kind", ["temporal", "spatial"])
def test_a_trained_policy_plays_float32_even_where_bf16_is_native(kind, monkeypatch):
    """bf16 rounding flips sampled actions, so a policy file plays float32 on every CPU (docs/RULES.md
    §4.5): on a machine with native bf16, its actions and memory are those of the same weights built
    without bf16, while the bare network, as training runs it, still rounds."""
    from vsearch_core.agents.encoder import float32_only

    _force_bf16(monkeypatch, True)  # as on an AVX-512 BF16 or AMX CPU
    spec = make_spec("gaussian")
    torch.manual_seed(0)
    plain = make_agent(kind, spec.grid)
    torch.manual_seed(0)
    half = make_agent(kind, spec.grid, bf16=True)
    obs, start = _obs(4, 5), torch.ones(4, dtype=torch.bool)
    with torch.no_grad():
        assert not torch.equal(plain(obs, plain.initial_state(4), start)[0], half(obs, half.initial_state(4), start)[0])
        with float32_only():
            assert torch.equal(plain(obs, plain.initial_state(4), start)[0], half(obs, half.initial_state(4), start)[0])
    levels = list(range(12))
    plays = [play_episodes(SearchEngine(dataclasses.replace(spec, max_steps=60), len(levels)),
                           make_trained_policy(agent, "p"), levels, seed=3, record_memory=True) for agent in (plain, half)]
    for a, b in zip(*plays):
        assert np.array_equal(a.actions, b.actions)
        if kind == "spatial":
            assert np.array_equal(a.memory, b.memory)


@pytest.mark.parametrize(("env", "kind", "deterministic"), [
    ("gaussian", "spatial", False), ("gaussian", "temporal", False), ("gaussian", "spatial", True), ("camera", "temporal", False),
])
def test_a_compacted_batch_plays_exactly_the_full_batchs_episodes(env, kind, deterministic):
    """Running the network only for the episodes still playing changes nothing: every action, path,
    length and memory map equals the full batch's. A 150-step cap lets some episodes end at the cap
    while others end early, so the batch shrinks on the way, down to the padded floor and below it."""
    spec = dataclasses.replace(make_spec(env), max_steps=150)
    levels = list(range(5_000_000, 5_000_024))  # more than the floor of 16 rows, or nothing is compacted
    played = {}
    for compact in (False, True):
        policy = load_policy(kind, spec, deterministic=deterministic)
        played[compact] = evaluate(spec, policy, levels=levels, runs=1, seed=7, compact=compact,
                                   record_memory=kind == "spatial").records
    full, compacted = played[False], played[True]
    lengths = sorted(e.steps for run in full for e in run)
    assert lengths[len(levels) - policy.SUBSET_FLOOR] < lengths[-1], f"the batch must fall below the floor: {lengths}"
    for run_full, run_compact in zip(full, compacted):
        for a, b in zip(run_full, run_compact):
            assert (a.actions, a.positions, a.steps, a.success) == (b.actions, b.positions, b.steps, b.success)
            if kind == "spatial":
                assert np.array_equal(a.memory, b.memory)
