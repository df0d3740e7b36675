"""The Nature CNN (Mnih et al. 2015) that turns a 64×64 RGB view into the latent y (docs/RULES.md §6)."""

from __future__ import annotations

import contextlib
import functools
import threading
from collections.abc import Iterator

import numpy as np
import torch
from torch import nn

VIEW = 64


@functools.cache
def native_bf16(device_type: str) -> bool:
    """Whether bfloat16 autocast runs natively on this device.

    A CPU without AVX-512 BF16 or AMX emulates it, and there it is about 10x slower than
    float32 (measured on an AVX2 EPYC: spatial agent, batch 64, 0.84 s against 0.08 s a
    step; batch 1, 35 against 12 ms). So `bf16=True` means "where the hardware has it":
    elsewhere the layers run in float32, which only changes rounding.
    """
    if device_type == "cuda":
        return True
    if device_type != "cpu":
        return False
    checks = (getattr(torch.cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported"))
    return any(bool(check()) for check in checks if check is not None)


_plays = threading.local()  # autocast is per thread in torch, and so is this


@contextlib.contextmanager
def float32_only() -> Iterator[None]:
    """Inside it, `bf16=True` layers run float32 whatever the hardware has.

    A trained policy plays in float32 everywhere (`TrainedPolicy.act`, docs/RULES.md §4.5):
    bfloat16 rounding flips sampled actions, so the same file would score differently on a
    CPU with AVX-512 BF16 than on one without (measured: the shipped gaussian temporal policy,
    40 levels, 121.9 against 137.8 steps). `ppo.train` trains inside it too, so that a run's
    arithmetic does not depend on the CPU its next piece draws; only the throughput benchmark
    leaves it (`train(bf16_where_native=True)`).
    """
    before = getattr(_plays, "float32", False)
    _plays.float32 = True
    try:
        yield
    finally:
        _plays.float32 = before


def bf16_runs(device_type: str) -> bool:
    """Whether a `bf16=True` layer runs bfloat16 here and now: natively, and not inside `float32_only`."""
    return not getattr(_plays, "float32", False) and native_bf16(device_type)


def layer_init(layer: nn.Module, std: float = float(np.sqrt(2)), bias: float = 0.0) -> nn.Module:
    """Orthogonal weights and constant bias, the PPO habit that keeps early updates sane."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


class NatureCNN(nn.Module):
    """uint8 image [N, 64, 64, 3] → features [N, out_dim]; scaled by 1/255, ReLU after every layer.

    `bf16=True` runs the layers under bfloat16 autocast (weights stay float32, features come
    back float32) where the hardware has it natively (`native_bf16`) and the caller is not inside
    `float32_only`, which training and play always are: docs/PERFORMANCE.md measures the lever
    (1.24-1.38x for the whole trainer on an AVX-512 BF16 EPYC) and says why it is declined.
    """

    def __init__(self, out_dim: int = 512, bf16: bool = False):
        super().__init__()
        self.bf16 = bf16
        self.convs = nn.Sequential(
            layer_init(nn.Conv2d(3, 32, 8, stride=4)),
            nn.ReLU(),
            layer_init(nn.Conv2d(32, 64, 4, stride=2)),
            nn.ReLU(),
            layer_init(nn.Conv2d(64, 64, 3, stride=1)),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, 3, VIEW, VIEW)).shape[1]
        self.fc = nn.Sequential(layer_init(nn.Linear(flat, out_dim)), nn.ReLU())
        self.out_dim = out_dim

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        # scale in the image's own NHWC layout (contiguous, fast), then view it as NCHW: that
        # is channels_last memory, which the oneDNN convolutions prefer anyway
        x = image.float().div_(255.0).permute(0, 3, 1, 2)
        if not (self.bf16 and bf16_runs(x.device.type)):
            return self.fc(self.convs(x))
        with torch.autocast(device_type=x.device.type, dtype=torch.bfloat16):
            y = self.fc(self.convs(x))
        return y.float()
