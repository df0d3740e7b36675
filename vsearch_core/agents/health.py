"""How healthy is a recurrent policy's memory? The figures `vsearch campaign health` reports,
and every validation of `vsearch train` logs beside its scores (validation.csv, `health_*`).

A recurrent PPO run can stop learning without a NaN or a loss spike: the encoder's features
grow until the memory's squashing nonlinearities (the LSTM's sigmoid and tanh gates, the
spatial map's tanh write) sit flat, their gradients vanish, and the policy stops depending on
what it sees. These figures come from a network's own play on validation levels (never the
test levels):

- `feature_mean`: the mean encoder feature (ReLU outputs), and `live_units` the share of the
  encoder's units that fire on at least one view;
- `saturation`: the share of the memory's nonlinearities whose derivative is below 1 % of its
  largest value (sigmoid: 4σ(1−σ) < 0.01, |z| > 5.3; tanh: 1 − tanh² < 0.01, |z| > 3.0). For the
  temporal core these are the LSTM's four gates at every step; for the spatial core, the write
  vector ω of every step;
- `policy_spread`: the std over steps of each action's probability, averaged over actions: how
  much the policy's choice depends on what it sees and remembers; `value_spread` the same for the
  value;
- `entropy`: the policy's mean entropy (log 5 = 1.609 is uniform).

A network is flagged `saturated` when `saturation` is at least SATURATED (0.9).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import torch

from ..engine import SearchEngine
from ..envs.specs import EnvSpec

SATURATED = 0.9
HEALTH_LEVELS, HEALTH_STEPS = 32, 64  # the validation levels measured, and the sampled steps played on each
FLAT_DERIVATIVE = 0.01  # a nonlinearity counts as flat where its derivative is below 1 % of its peak


@dataclass(frozen=True)
class Health:
    source: str
    kind: str
    global_step: int | None
    feature_mean: float
    live_units: float
    saturation: float
    policy_spread: float
    value_spread: float
    entropy: float

    @property
    def saturated(self) -> bool:
        return self.saturation >= SATURATED

    def as_dict(self) -> dict:
        return {**asdict(self), "saturated": self.saturated}


def _lstm_flat_share(lstm: torch.nn.LSTM, x: torch.Tensor, h_prev: torch.Tensor) -> float:
    """The share of the four gates (input, forget, cell, output) that are flat at this step."""
    z = x @ lstm.weight_ih_l0.T + lstm.bias_ih_l0 + h_prev @ lstm.weight_hh_l0.T + lstm.bias_hh_l0
    i, f, g, o = z.chunk(4, dim=1)
    sig = torch.sigmoid(torch.cat([i, f, o], dim=1))
    flat_sig = (4 * sig * (1 - sig) < FLAT_DERIVATIVE).sum().item()
    flat_tanh = (1 - torch.tanh(g) ** 2 < FLAT_DERIVATIVE).sum().item()
    return (flat_sig + flat_tanh) / z.numel()


def measure(agent, spec: EnvSpec, levels: Sequence[int], *, steps: int = HEALTH_STEPS, seed: int = 0,
            source: str = "", global_step: int | None = None, engine: SearchEngine | None = None) -> Health:
    """Play `steps` sampled steps on each level (an episode that ends restarts its level) and measure.

    `engine` (one env per level) may be kept between calls, so its scenes are built once; the
    agent is left in the train/eval mode it came in, and its own RNG is not touched (the action
    sampling has its own generator), so measuring during training changes nothing it does."""
    from .temporal import position_onehots

    was_training = agent.training
    agent.eval()
    device = agent.actor.weight.device
    b = len(levels)
    engine = engine or SearchEngine(spec, b, pool_capacity=b + 1)
    image, position = engine.reset(levels=list(levels))
    state = agent.initial_state(b)
    first = torch.ones(b, dtype=torch.bool, device=device)
    generator = torch.Generator().manual_seed(seed)
    rows = torch.arange(b, device=device)
    features, probs, values, flat = [], [], [], []
    with torch.no_grad():
        for _ in range(steps):
            img, pos = torch.as_tensor(image, device=device), torch.as_tensor(position, device=device)
            y = agent.encoder(img)
            if agent.kind == "temporal":
                x = torch.cat([y, position_onehots(pos, agent.core.grid)], dim=1)
                flat.append(_lstm_flat_share(agent.core.lstm, x, state[0] * (~first).float()[:, None]))
            logits, value, state = agent((img, pos), state, first)
            if agent.kind == "spatial":  # the write vector ω, now at the cell the step started on
                omega = state[0][rows, :, pos[:, 0], pos[:, 1]]
                flat.append((1 - omega**2 < FLAT_DERIVATIVE).float().mean().item())
            p = torch.softmax(logits, dim=-1).float().cpu()
            features.append(y.float().cpu())
            probs.append(p)
            values.append(value.float().cpu())
            result = engine.step(torch.multinomial(p, 1, generator=generator).squeeze(1).numpy())
            image, position = result.image, result.position
            done = result.terminated | result.truncated
            if done.any():
                image, position = engine.reset(levels=engine.level[done].copy(), mask=done)
            first = torch.as_tensor(done, device=device)
    agent.train(was_training)
    y, p, v = torch.cat(features), torch.cat(probs), torch.cat(values)
    return Health(
        source=source,
        kind=agent.kind,
        global_step=global_step,
        feature_mean=float(y.mean()),
        live_units=float((y > 0).any(dim=0).float().mean()),
        saturation=float(np.mean(flat)),
        policy_spread=float(p.std(dim=0).mean()),
        value_spread=float(v.std()),
        entropy=float(-(p * p.clamp_min(1e-12).log()).sum(dim=1).mean()),
    )


