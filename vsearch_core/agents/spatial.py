"""The spatial memory core: a C×H×W feature map read by a CNN and written at the current cell.

SPEC §5 / thesis 3.3.1. Per step, with z the map before this step's write:
    ρ = FC64(conv32(conv32(conv32(z))))          read
    ω = MLP([y, ρ, z(p)]) → C dims                write vector (tanh, so a written cell is
                                                  never confused with an unwritten zero one)
    q = MLP(onehot(p)) → 64                       position
    h = [ρ, ω, q];  z(p) ← ω, every other cell unchanged.

Channels C: the thesis text says 64, the reference implementation used 32; we default to
32. `read_position=True` adds the one-hot position as one extra input plane of the read
CNN, so that its 3×3 convolutions can see which neighbours of the current cell were
already written. That is our one addition to the thesis's read, made because at CPU
budgets it is what lets the agent learn to avoid revisits early; set it False for the
thesis's exact read.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .encoder import layer_init

MapState = tuple[torch.Tensor]


class SpatialCore(nn.Module):
    """Feature-map memory addressed by position; the state is the map itself, (z,)."""

    def __init__(
        self,
        grid: tuple[int, int],
        feature_dim: int = 512,
        channels: int = 32,
        read_dim: int = 64,
        position_dim: int = 64,
        write_hidden: int = 256,
        read_position: bool = True,
        bf16: bool = False,
    ):
        super().__init__()
        self.bf16 = bf16  # the read CNN under bfloat16 autocast; the map itself stays float32
        self.grid = h, w = (int(grid[0]), int(grid[1]))
        self.channels = channels
        self.read_position = read_position
        read_in = channels + (1 if read_position else 0)
        self.read = nn.Sequential(
            layer_init(nn.Conv2d(read_in, 32, 3, padding=1)),
            nn.ReLU(),
            layer_init(nn.Conv2d(32, 32, 3, padding=1)),
            nn.ReLU(),
            layer_init(nn.Conv2d(32, 32, 3, padding=1)),
            nn.ReLU(),
            nn.Flatten(),
            layer_init(nn.Linear(32 * h * w, read_dim)),
            nn.ReLU(),
        )
        self.write = nn.Sequential(
            layer_init(nn.Linear(feature_dim + read_dim + channels, write_hidden)),
            nn.ReLU(),
            layer_init(nn.Linear(write_hidden, channels), std=1.0),
            nn.Tanh(),
        )
        self.position = nn.Sequential(
            layer_init(nn.Linear(h * w, position_dim)),
            nn.ReLU(),
            layer_init(nn.Linear(position_dim, position_dim)),
            nn.ReLU(),
        )
        self.out_dim = read_dim + channels + position_dim

    def initial_state(self, batch: int, device: torch.device | str = "cpu") -> MapState:
        h, w = self.grid
        return (torch.zeros(batch, self.channels, h, w, device=device),)

    def step(
        self, y: torch.Tensor, position: torch.Tensor, state: MapState, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, MapState]:
        """One env step: zero the map where an episode starts, read, write ω at p only."""
        h, w = self.grid
        z = state[0] * (~episode_start).float()[:, None, None, None]
        n = z.shape[0]
        cell = position[:, 0] * w + position[:, 1]
        here = F.one_hot(cell, h * w).float()  # [N, H*W]
        here_plane = here.view(n, 1, h, w)
        read_in = torch.cat([z, here_plane], dim=1) if self.read_position else z
        with torch.autocast(device_type=z.device.type, dtype=torch.bfloat16, enabled=self.bf16):
            rho = self.read(read_in).float()
        z_here = torch.einsum("nck,nk->nc", z.flatten(2), here)
        omega = self.write(torch.cat([y, rho, z_here], dim=1))
        q = self.position(here)
        z = z * (1.0 - here_plane) + omega[:, :, None, None] * here_plane
        return torch.cat([rho, omega, q], dim=1), (z,)
