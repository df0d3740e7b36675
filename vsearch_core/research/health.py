"""`vsearch campaign health`: has a network's memory gone numb?

A recurrent PPO run can stop learning without a NaN or a loss spike: the encoder's features
grow until the memory's squashing nonlinearities (the LSTM's sigmoid and tanh gates, the
spatial map's tanh write) sit flat, their gradients vanish, and the policy stops depending on
what it sees. Its training curve then drifts to the step limit while the value's explained
variance falls to 0 and the entropy climbs toward log 5. This module puts numbers on that,
from a network's own play on validation levels (never the test levels):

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

A file is flagged `saturated` when `saturation` is at least SATURATED (0.9). An untrained
network of the same architecture is measured beside the files, so each figure has its starting
point: at initialisation the policy is nearly uniform by design (the actor's weights start at
std 0.01), so a small `policy_spread` alone means nothing; saturation does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from ..agents.checkpoint import load_checkpoint
from ..engine import SearchEngine
from ..envs.specs import EnvSpec, SpecError, make_spec, validation_levels

SATURATED = 0.9
FLAT_DERIVATIVE = 0.01  # a nonlinearity counts as flat where its derivative is below 1 % of its peak
RUN_FILES = ("best.pt", "checkpoint.pt", "agent.pt")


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


def measure(agent, spec: EnvSpec, levels: Sequence[int], *, steps: int = 64, seed: int = 0,
            source: str = "", global_step: int | None = None) -> Health:
    """Play `steps` sampled steps on each level (an episode that ends restarts its level) and measure."""
    from ..agents.temporal import position_onehots

    agent = agent.eval()
    b = len(levels)
    engine = SearchEngine(spec, b, pool_capacity=b + 1)
    image, position = engine.reset(levels=list(levels))
    state = agent.initial_state(b)
    first = torch.ones(b, dtype=torch.bool)
    generator = torch.Generator().manual_seed(seed)
    rows = torch.arange(b)
    features, probs, values, flat = [], [], [], []
    with torch.no_grad():
        for _ in range(steps):
            img, pos = torch.as_tensor(image), torch.as_tensor(position)
            y = agent.encoder(img)
            if agent.kind == "temporal":
                x = torch.cat([y, position_onehots(pos, agent.core.grid)], dim=1)
                flat.append(_lstm_flat_share(agent.core.lstm, x, state[0] * (~first).float()[:, None]))
            logits, value, state = agent((img, pos), state, first)
            if agent.kind == "spatial":  # the write vector ω, now at the cell the step started on
                omega = state[0][rows, :, pos[:, 0], pos[:, 1]]
                flat.append((1 - omega**2 < FLAT_DERIVATIVE).float().mean().item())
            p = torch.softmax(logits, dim=-1)
            features.append(y)
            probs.append(p)
            values.append(value)
            result = engine.step(torch.multinomial(p, 1, generator=generator).squeeze(1).numpy())
            image, position = result.image, result.position
            done = result.terminated | result.truncated
            if done.any():
                image, position = engine.reset(levels=engine.level[done].copy(), mask=done)
            first = torch.as_tensor(done)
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


def weight_files(paths: Sequence[str | Path]) -> list[Path]:
    """Files as given; a run directory stands for its best.pt, checkpoint.pt and agent.pt."""
    out = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            found = [path / name for name in RUN_FILES if (path / name).is_file()]
            if not found:
                raise SpecError(f"{path} holds none of {', '.join(RUN_FILES)}; an archived run needs "
                                f"`vsearch campaign restore {path}` first")
            out += found
        elif path.is_file():
            out.append(path)
        else:
            raise SpecError(f"no weights file or run directory at {path}")
    return out


def health_report(paths: Sequence[str | Path], *, episodes: int = 32, steps: int = 64, seed: int = 0) -> list[Health]:
    """Each file's health, then an untrained network's for each architecture among them."""
    from ..agents.actor_critic import ActorCritic
    from ..agents.checkpoint import agent_from_checkpoint

    levels = validation_levels(episodes)
    reports, baselines = [], {}
    for path in weight_files(paths):
        ckpt = load_checkpoint(path)
        spec = make_spec(ckpt["env"], tuple(int(g) for g in ckpt["grid"]))
        reports.append(measure(agent_from_checkpoint(ckpt), spec, levels, steps=steps, seed=seed,
                               source=str(path), global_step=ckpt.get("global_step")))
        key = (ckpt["kind"], spec.name, spec.grid, repr(sorted(ckpt["arch"].items())))
        baselines.setdefault(key, (spec, ckpt))
    for (kind, name, grid, _), (spec, ckpt) in baselines.items():
        torch.manual_seed(seed)
        untrained = ActorCritic(kind, grid, ckpt["arch"])
        reports.append(measure(untrained, spec, levels, steps=steps, seed=seed,
                               source=f"untrained {name} {kind} {grid[0]}x{grid[1]}"))
    return reports
