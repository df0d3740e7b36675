"""The spatial memory core: a C×H×W feature map read by a CNN and written at the current cell.

docs/RULES.md §6 / thesis 3.3.1. Per step, with z the map before this step's write:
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

from .encoder import bf16_runs, layer_init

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

    def sequence(
        self, y: torch.Tensor, positions: torch.Tensor, episode_starts: torch.Tensor, state: MapState
    ) -> tuple[torch.Tensor, MapState]:
        """y [T, N, F], positions [T, N, 2], starts [T, N] → h [T, N, out_dim] and the final map.

        Only the read CNN and the write depend on the map, so they alone run step by step;
        the position MLP and the image's share of the write MLP's first layer (a linear map
        of y) run once for all T. `step` is the same code with T = 1.
        """
        h, w = self.grid
        t_steps, n = episode_starts.shape
        cells = positions[..., 0] * w + positions[..., 1]  # [T, N]
        here = F.one_hot(cells, h * w).to(y.dtype)  # [T, N, H*W]
        q = self.position(here)
        first, feature_dim = self.write[0], y.shape[-1]
        read_dim = first.in_features - feature_dim - self.channels
        w_rho = first.weight[:, feature_dim : feature_dim + read_dim]
        w_z = first.weight[:, feature_dim + read_dim :]
        pre_y = F.linear(y, first.weight[:, :feature_dim], first.bias)  # [T, N, hidden]
        z = state[0]
        bf16 = self.bf16 and bf16_runs(z.device.type)
        rows = torch.arange(n, device=z.device)
        out = []
        for t in range(t_steps):
            z = z * (~episode_starts[t]).to(z.dtype)[:, None, None, None]
            plane = here[t].view(n, 1, h, w)
            read_in = torch.cat([z, plane], dim=1) if self.read_position else z
            with torch.autocast(device_type=z.device.type, dtype=torch.bfloat16, enabled=bf16):
                rho = self.read(read_in).float()
            z_here = z.flatten(2)[rows, :, cells[t]]  # [N, C]
            omega = self.write[3](self.write[2](F.relu(pre_y[t] + F.linear(rho, w_rho) + F.linear(z_here, w_z))))
            z = z * (1.0 - plane) + omega[:, :, None, None] * plane
            out.append(torch.cat([rho, omega], dim=1))
        return torch.cat([torch.stack(out), q], dim=2), (z,)

    def step(
        self, y: torch.Tensor, position: torch.Tensor, state: MapState, episode_start: torch.Tensor
    ) -> tuple[torch.Tensor, MapState]:
        """One env step: zero the map where an episode starts, read, write ω at p only."""
        out, state = self.sequence(y[None], position[None], episode_start[None], state)
        return out[0], state
