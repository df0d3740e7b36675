"""The temporal memory core: one LSTM(128) over [y, onehot(row), onehot(col)] (SPEC §5)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

LSTMState = tuple[torch.Tensor, torch.Tensor]


def position_onehots(position: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
    """int64 [N, 2] (row, col) → float [N, H + W]: one-hot row next to one-hot col."""
    h, w = grid
    return torch.cat([F.one_hot(position[:, 0], h), F.one_hot(position[:, 1], w)], dim=1).float()


class TemporalCore(nn.Module):
    """A single LSTM cell stepped once per env step; its (h, c) is the episode memory."""

    def __init__(self, grid: tuple[int, int], feature_dim: int = 512, hidden: int = 128):
        super().__init__()
        self.grid = (int(grid[0]), int(grid[1]))
        self.hidden = hidden
        self.lstm = nn.LSTMCell(feature_dim + sum(self.grid), hidden)
        for name, param in self.lstm.named_parameters():
            if "bias" in name:
                nn.init.constant_(param, 0.0)
            else:
                nn.init.orthogonal_(param, 1.0)
        self.out_dim = hidden

    def initial_state(self, batch: int, device: torch.device | str = "cpu") -> LSTMState:
        zeros = torch.zeros(batch, self.hidden, device=device)
        return zeros, zeros.clone()

    def step(
        self, y: torch.Tensor, position: torch.Tensor, state: LSTMState, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, LSTMState]:
        """One env step: the memory is zeroed where an episode starts, then updated."""
        keep = (~episode_start).float()[:, None]
        h, c = state[0] * keep, state[1] * keep
        h, c = self.lstm(torch.cat([y, position_onehots(position, self.grid)], dim=1), (h, c))
        return h, (h, c)
