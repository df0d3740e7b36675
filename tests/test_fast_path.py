"""The trainer's fast path gives the losses and gradients of a plain per-step computation.

The reference below is written from docs/RULES.md §6 directly: the encoder on every frame, an
LSTMCell (temporal) or the read/write/position formulas (spatial) one step at a time. The
fast path (`forward_sequence` with view dedup, the fused LSTM over segments, the spatial
core's map-independent parts for all T at once) must match it on a batch with repeated
views and episode starts in the middle.
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from vsearch_core.agents.actor_critic import make_agent

GRID = (4, 4)


def _batch(t: int = 12, n: int = 5, levels: int = 2):
    g = torch.Generator().manual_seed(7)
    # a few levels × cells, each with a fixed random view, so that views repeat
    palette = torch.randint(0, 256, (levels, *GRID, 64, 64, 3), dtype=torch.uint8, generator=g)
    level = torch.randint(0, levels, (t, n), generator=g)
    positions = torch.randint(0, GRID[0], (t, n, 2), generator=g)
    images = palette[level, positions[..., 0], positions[..., 1]]
    keys = (level * GRID[0] + positions[..., 0]) * GRID[1] + positions[..., 1]
    starts = torch.zeros(t, n, dtype=torch.bool)
    starts[0, :2] = True
    starts[4, 1] = starts[4, 3] = starts[9, 0] = True
    actions = torch.randint(0, 5, (t, n), generator=g)
    return images, positions, keys, starts, actions


def _reference_core_step(agent, y, position, state, start):
    core = agent.core
    if agent.kind == "temporal":
        cell = torch.nn.LSTMCell(core.lstm.input_size, core.hidden)
        cell.weight_ih, cell.weight_hh = core.lstm.weight_ih_l0, core.lstm.weight_hh_l0
        cell.bias_ih, cell.bias_hh = core.lstm.bias_ih_l0, core.lstm.bias_hh_l0
        keep = (~start).float()[:, None]
        x = torch.cat([y, F.one_hot(position[:, 0], GRID[0]), F.one_hot(position[:, 1], GRID[1])], dim=1).float()
        h, c = cell(x, (state[0] * keep, state[1] * keep))
        return h, (h, c)
    z = state[0] * (~start).float()[:, None, None, None]
    here = F.one_hot(position[:, 0] * GRID[1] + position[:, 1], GRID[0] * GRID[1]).float()
    plane = here.view(-1, 1, *GRID)
    rho = core.read(torch.cat([z, plane], dim=1) if core.read_position else z)
    z_here = (z.flatten(2) * here[:, None, :]).sum(2)
    omega = core.write(torch.cat([y, rho, z_here], dim=1))
    q = core.position(here)
    return torch.cat([rho, omega, q], dim=1), (z * (1 - plane) + omega[:, :, None, None] * plane,)


def _loss(logits, values, actions):
    logp = torch.distributions.Categorical(logits=logits).log_prob(actions)
    return -(logp * torch.linspace(-1, 1, logp.numel()).view_as(logp)).mean() + (values ** 2).mean()


@pytest.mark.parametrize("kind,read_position", [("temporal", None), ("spatial", False), ("spatial", True)])
def test_fast_path_matches_plain_per_step_losses_and_gradients(kind, read_position):
    torch.manual_seed(0)
    arch = {} if read_position is None else {"channels": 8, "read_position": read_position}
    agent = make_agent(kind, GRID, **arch)
    images, positions, keys, starts, actions = _batch()
    n = starts.shape[1]
    state0 = tuple(s + 0.1 for s in agent.initial_state(n))  # a non-zero carried state at the segment start

    logits, values, _ = agent.forward_sequence(images, positions, starts, state0, view_keys=keys)
    fast = _loss(logits, values, actions)
    fast_grads = torch.autograd.grad(fast, list(agent.parameters()), allow_unused=True)

    state, out = state0, []
    for t in range(starts.shape[0]):
        h, state = _reference_core_step(agent, agent.encoder(images[t]), positions[t], state, starts[t])
        out.append(h)
    h = torch.stack(out)
    plain = _loss(agent.actor(h), agent.critic(h).squeeze(-1), actions)
    plain_grads = torch.autograd.grad(plain, list(agent.parameters()), allow_unused=True)

    assert torch.allclose(fast, plain, rtol=1e-5, atol=1e-6)
    for (name, _), a, b in zip(agent.named_parameters(), fast_grads, plain_grads):
        if b is None:
            assert a is None or not a.any(), name
            continue
        assert torch.allclose(a, b, rtol=1e-4, atol=1e-6), f"{name}: max diff {(a - b).abs().max():.2e}"
    assert keys.unique().numel() < keys.numel(), "the batch must repeat views for dedup to be tested"


def test_old_lstm_cell_checkpoints_still_load():
    agent = make_agent("temporal", GRID)
    old = {k.replace("_l0", ""): v for k, v in agent.state_dict().items()}
    assert "core.lstm.weight_ih" in old
    fresh = make_agent("temporal", GRID)
    fresh.load_state_dict(old)
    assert torch.equal(fresh.core.lstm.weight_ih_l0, agent.core.lstm.weight_ih_l0)
