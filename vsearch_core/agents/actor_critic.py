"""Encoder + memory core + policy and value heads: one recurrent actor-critic (docs/RULES.md §6)."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from ..engine import NUM_ACTIONS
from .config import AGENT_KINDS
from .encoder import NatureCNN, layer_init
from .spatial import SpatialCore
from .temporal import TemporalCore

State = tuple[torch.Tensor, ...]  # every tensor has the batch first, so states index like data


class ActorCritic(nn.Module):
    """`forward(obs, state, episode_start) -> logits, value, new_state`, one env step at a time.

    `obs` is (image uint8 [N, 64, 64, 3], position int64 [N, 2]). `forward_sequence` runs
    a whole rollout segment: the CNN over every frame at once, then the core step by step.
    """

    def __init__(self, kind: str, grid: tuple[int, int], arch: dict[str, Any] | None = None):
        super().__init__()
        if kind not in AGENT_KINDS:
            raise ValueError(f"unknown agent kind {kind!r}; choose one of {AGENT_KINDS}")
        self.kind = kind
        self.grid = (int(grid[0]), int(grid[1]))
        self.arch = dict(arch or {})
        encoder_keys = ("feature_dim",) if kind == "spatial" else ("feature_dim", "bf16")
        self.encoder = NatureCNN(self.arch.get("feature_dim", 512), bf16=bool(self.arch.get("bf16", False)))
        core_cls = TemporalCore if kind == "temporal" else SpatialCore
        self.core = core_cls(self.grid, self.encoder.out_dim, **{k: v for k, v in self.arch.items() if k not in encoder_keys})
        self.actor = layer_init(nn.Linear(self.core.out_dim, NUM_ACTIONS), std=0.01)
        self.critic = layer_init(nn.Linear(self.core.out_dim, 1), std=1.0)

    def initial_state(self, batch: int, device: torch.device | str | None = None) -> State:
        return self.core.initial_state(batch, device or self.actor.weight.device)

    def forward(
        self, obs: tuple[torch.Tensor, torch.Tensor], state: State, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, State]:
        image, position = obs
        h, state = self.core.step(self.encoder(image), position, state, episode_start)
        return self.actor(h), self.critic(h).squeeze(-1), state

    def forward_sequence(
        self,
        images: torch.Tensor,
        positions: torch.Tensor,
        episode_starts: torch.Tensor,
        state: State,
        view_keys: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """images [T, N, 64, 64, 3], positions [T, N, 2], starts [T, N] → logits [T, N, 5], values [T, N].

        The same numbers as calling `forward` step by step, computed faster:
        - `view_keys` [T, N] (one id per distinct view, e.g. level × cells + cell) runs the
          encoder once per distinct view and gathers the features back, so a revisited cell
          costs nothing; autograd sums the gathered copies' gradients;
        - the core does every map-independent part for all T at once (`core.sequence`).
        """
        t, n = episode_starts.shape
        flat = images.reshape(t * n, *images.shape[2:])
        if view_keys is None:
            features = self.encoder(flat)
        else:
            _, inverse = torch.unique(view_keys.reshape(-1), return_inverse=True)
            first = torch.full((int(inverse.max()) + 1,), t * n, dtype=torch.long, device=inverse.device)
            first.scatter_reduce_(0, inverse, torch.arange(t * n, device=inverse.device), reduce="amin")
            features = self.encoder(flat[first])[inverse]
        h, state = self.core.sequence(features.view(t, n, -1), positions, episode_starts, state)
        return self.actor(h), self.critic(h).squeeze(-1), state


def make_agent(kind: str, grid: tuple[int, int], **arch: Any) -> ActorCritic:
    """Build an untrained agent; `arch` goes to the core (e.g. channels=64 for the spatial map)."""
    return ActorCritic(kind, grid, arch)
