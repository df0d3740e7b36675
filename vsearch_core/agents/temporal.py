"""The temporal memory core: one LSTM(128) over [y, onehot(row), onehot(col)] (docs/RULES.md §6)."""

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
    """A single LSTM layer; its (h, c) is the episode memory, zeroed where an episode starts.

    `sequence` runs torch's fused LSTM once per stretch of steps between episode starts
    (any env's), instead of one cell call per step; `step` is the same code with T = 1.
    """

    def __init__(self, grid: tuple[int, int], feature_dim: int = 512, hidden: int = 128):
        super().__init__()
        self.grid = (int(grid[0]), int(grid[1]))
        self.hidden = hidden
        self.lstm = nn.LSTM(feature_dim + sum(self.grid), hidden)
        for name, param in self.lstm.named_parameters():
            if "bias" in name:
                nn.init.constant_(param, 0.0)
            else:
                nn.init.orthogonal_(param, 1.0)
        self.out_dim = hidden
        self._register_load_state_dict_pre_hook(_from_lstm_cell_names)

    def initial_state(self, batch: int, device: torch.device | str = "cpu") -> LSTMState:
        zeros = torch.zeros(batch, self.hidden, device=device)
        return zeros, zeros.clone()

    def sequence(
        self, y: torch.Tensor, positions: torch.Tensor, episode_starts: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]:
        """y [T, N, F], positions [T, N, 2], starts [T, N] → hidden [T, N, 128] and the final (h, c)."""
        t_steps, n = episode_starts.shape
        x = torch.cat([y, position_onehots(positions.reshape(-1, 2), self.grid).view(t_steps, n, -1)], dim=2)
        cuts = (torch.nonzero(episode_starts[1:].any(dim=1)).flatten() + 1).tolist()
        h, c = state
        out = []
        for a, b in zip([0, *cuts], [*cuts, t_steps]):
            keep = (~episode_starts[a]).to(h.dtype)[:, None]
            seg, (h, c) = self.lstm(x[a:b], ((h * keep)[None], (c * keep)[None]))
            h, c = h[0], c[0]
            out.append(seg)
        return torch.cat(out) if len(out) > 1 else out[0], (h, c)

    def step(
        self, y: torch.Tensor, position: torch.Tensor, state: LSTMState, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, LSTMState]:
        """One env step: the memory is zeroed where an episode starts, then updated."""
        out, state = self.sequence(y[None], position[None], episode_start[None], state)
        return out[0], state


def _from_lstm_cell_names(state_dict, prefix, *_args) -> None:
    """Checkpoints written with nn.LSTMCell name its tensors without nn.LSTM's `_l0` suffix."""
    for name in ("weight_ih", "weight_hh", "bias_ih", "bias_hh"):
        old = f"{prefix}lstm.{name}"
        if old in state_dict:
            state_dict[f"{old}_l0"] = state_dict.pop(old)
