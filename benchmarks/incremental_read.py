"""An incremental spatial read against the full one: does recomputing only what a write changes pay?

A write changes one cell of the map, so between two steps the read CNN's three 3×3 conv
layers change only in the 3×3, 5×5 and 7×7 windows around that cell. Recomputing just those
windows (im2col gathered from a zero-padded frame, one matmul per layer, scattered back)
is exact and needs about 3× fewer multiply-adds than the full read on the 10×10 map. This
script checks that it is exact, then times forward + backward through a whole sequence of
reads and writes, per env step, against the full read (`SpatialCore.read`, the baseline),
in the same run, with 1 torch thread. The shapes are the training benchmark's update
minibatch (8 envs × 128 steps) and the campaign's (16 × 16).

    python benchmarks/incremental_read.py [--shapes 8x128 16x16] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vsearch_core.agents.spatial import SpatialCore  # noqa: E402

GRID = (10, 10)
HALO = 4  # the 7×7 output window's 3×3 taps reach 4 cells past its centre


def full_reads(read: torch.nn.Sequential, z: torch.Tensor, cells: torch.Tensor, omegas: torch.Tensor) -> torch.Tensor:
    """The baseline: the whole read CNN at every step, then the write at this step's cell."""
    h, w = GRID
    out = []
    for t in range(cells.shape[0]):
        out.append(read(z))
        plane = F.one_hot(cells[t], h * w).to(z.dtype).view(-1, 1, h, w)
        z = z * (1 - plane) + omegas[t][:, :, None, None] * plane
    return torch.stack(out)


class IncrementalRead:
    """The same reads, each conv layer recomputed only in the window the last write changed."""

    def __init__(self, read: torch.nn.Sequential):
        self.convs = [m for m in read if isinstance(m, torch.nn.Conv2d)]
        self.fc = next(m for m in read if isinstance(m, torch.nn.Linear))
        h, w = GRID
        self.frame = (h + 2 * HALO, w + 2 * HALO)
        rows, cols = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        centre = torch.stack([rows.reshape(-1), cols.reshape(-1)], 1)  # [cells, 2]
        self.window, self.inside, self.taps = {}, {}, {}
        for k in (3, 5, 7):
            d = torch.arange(k) - k // 2
            wi = centre[:, 0, None, None] + d[None, :, None]  # [cells, k, 1]
            wj = centre[:, 1, None, None] + d[None, None, :]  # [cells, 1, k]
            self.window[k] = self._flat(wi, wj).reshape(h * w, k * k)
            self.inside[k] = ((wi >= 0) & (wi < h) & (wj >= 0) & (wj < w)).reshape(h * w, 1, k * k).float()
            taps = [self._flat(wi + a, wj + b).reshape(h * w, k * k) for a in (-1, 0, 1) for b in (-1, 0, 1)]
            self.taps[k] = torch.stack(taps, 1).reshape(h * w, 9 * k * k)  # conv weight order: (in, kh, kw)

    def _flat(self, i: torch.Tensor, j: torch.Tensor) -> torch.Tensor:
        return (i + HALO) * self.frame[1] + (j + HALO)

    def __call__(self, z: torch.Tensor, cells: torch.Tensor, omegas: torch.Tensor) -> torch.Tensor:
        h, w = GRID
        n = z.shape[0]
        pad = (HALO,) * 4
        frames, x = [F.pad(z, pad)], z
        for conv in self.convs:  # the full read once, at the start of the sequence
            x = F.relu(conv(x))
            frames.append(F.pad(x, pad))
        out = []
        for t in range(cells.shape[0]):
            out.append(F.relu(self.fc(frames[-1][:, :, HALO : HALO + h, HALO : HALO + w].flatten(1))))
            if t == cells.shape[0] - 1:
                break
            p = cells[t]
            frames[0] = self._put(frames[0], self.window[3][p][:, 4:5], omegas[t][:, :, None])
            for layer, conv in enumerate(self.convs):
                k, src = 3 + 2 * layer, frames[layer]
                cols = src.flatten(2).gather(2, self.taps[k][p][:, None, :].expand(n, src.shape[1], -1))
                cols = cols.view(n, src.shape[1] * 9, k * k)
                win = F.relu(conv.weight.flatten(1) @ cols + conv.bias[:, None]) * self.inside[k][p]
                frames[layer + 1] = self._put(frames[layer + 1], self.window[k][p], win)
        return torch.stack(out)

    def _put(self, frame: torch.Tensor, index: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
        n, c = frame.shape[:2]
        return frame.flatten(2).scatter(2, index[:, None, :].expand(n, c, -1), values).view(frame.shape)


def inputs(n: int, t: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    z = torch.randn(n, 32, *GRID, generator=g)
    cells = torch.randint(0, GRID[0] * GRID[1], (t, n), generator=g)
    omegas = torch.randn(t, n, 32, generator=g).tanh().requires_grad_()
    return z, cells, omegas


def us_per_step(fn, n: int, t: int, repeats: int) -> float:
    z, cells, omegas = inputs(n, t)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn(z, cells, omegas).sum().backward()
        best = min(best, time.perf_counter() - start)
    return 1e6 * best / (n * t)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--shapes", nargs="+", default=["8x128", "16x16"], help="envs × steps per sequence")
    ap.add_argument("--repeats", type=int, default=3, help="timed passes per cell (the fastest is shown)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    read = SpatialCore(GRID, read_position=False).read
    incremental = IncrementalRead(read)
    def full(*a):
        return full_reads(read, *a)

    z, cells, omegas = inputs(4, 24, seed=1)
    a, b = full(z, cells, omegas), incremental(z, cells, omegas)
    params = [omegas, *read.parameters()]
    grads = zip(torch.autograd.grad(a.square().sum(), params), torch.autograd.grad(b.square().sum(), params))
    exact = {"max_output_diff": (a - b).abs().max().item(),
             "max_grad_rel_diff": max(((x - y).abs().max() / x.abs().max()).item() for x, y in grads)}
    rows = []
    for shape in args.shapes:
        n, t = (int(v) for v in shape.split("x"))
        base = us_per_step(full, n, t, args.repeats)
        inc = us_per_step(incremental, n, t, args.repeats)
        rows.append({"envs": n, "steps": t, "full_us": base, "incremental_us": inc, "speedup": base / inc})
    result = {"exactness": exact, "rows": rows, "load_average": os.getloadavg()}
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"exact: outputs differ by at most {exact['max_output_diff']:.1e}, gradients by {exact['max_grad_rel_diff']:.1e} (relative)")
    print(f"forward + backward per env step, 1 torch thread, load average {os.getloadavg()[0]:.1f}; baseline: the full read")
    print(f"{'envs × steps':<14}{'full µs':>10}{'incremental µs':>16}{'speed-up':>10}")
    for r in rows:
        print(f"{str(r['envs']) + ' × ' + str(r['steps']):<14}{r['full_us']:>10.1f}{r['incremental_us']:>16.1f}{r['speedup']:>9.2f}×")
    return 0


if __name__ == "__main__":
    sys.exit(main())
