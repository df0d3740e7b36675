"""Three exact speed levers for the spatial trainer, each checked exact and timed against its baseline in the same run.

(a) **First-layer linearity.** A write changes one cell of the map, and the read CNN's first
    layer is linear before its ReLU, so after a write of ω at cell p its pre-activation moves
    by the outer product of the delta ω − z(p) with the 3×3 kernel, placed around p. Keeping
    that pre-activation as state and adding the outer product replaces the first conv layer's
    recompute; the other two conv layers and the FC still run in full. Baselines: the first
    conv layer recomputed (`SpatialCore.read[0]`), and the whole core step (`SpatialCore.step`),
    both at the rollout's batch; and the update's forward + backward through a whole
    minibatch sequence (`SpatialCore.sequence`). Exact: the same outputs and gradients, to fp32
    rounding (torch.allclose), checked on the real module's weights.
(b) **The rollout's reads in the first minibatch.** Before the first optimiser step the weights
    are the rollout's, so the first minibatch of the first epoch recomputes reads the rollout
    already made. Measured on a real rollout (`ppo.Rollout.collect`) and a real update
    (`ppo.update`) from the shipped weights: whether the reads recomputed there equal the
    rollout's bit for bit (they must, for the reuse to be exact), the read's share of that
    minibatch's forward, and the share of the whole update it could save (its read forwards,
    an upper bound: its backward still needs the activations, which a no-grad rollout drops).
(c) **Native bfloat16.** What this CPU has (torch's capability, /proc/cpuinfo's avx512_bf16 and
    amx_bf16 flags), what `native_bf16` decides, and what `bf16=True` then runs.

    python benchmarks/spatial_levers.py [--num-envs 64] [--num-steps 16] [--num-minibatches 4] [--epochs 2] [--repeats 5]
                                        [--clock wall|cpu] [--read-position] [--json]

The defaults are the campaign's shape (campaign/recipes/gaussian_spatial.toml): 64 envs × 16
steps, 4 minibatches, 2 epochs, the 10×10 map with C = 32 and the thesis's read (no cell
plane; `--read-position` adds it, as vsearch's default does). One torch thread.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vsearch_core.agents import encoder, ppo  # noqa: E402
from vsearch_core.agents.actor_critic import make_agent  # noqa: E402
from vsearch_core.agents.checkpoint import load_checkpoint  # noqa: E402
from vsearch_core.agents.spatial import SpatialCore  # noqa: E402
from vsearch_core.engine import SearchEngine  # noqa: E402
from vsearch_core.envs.specs import make_spec  # noqa: E402

clock = time.perf_counter  # --clock cpu: time.process_time, each side's own work on a shared machine
SHIPPED = Path(__file__).resolve().parents[1] / "vsearch_core" / "agents" / "shipped" / "gaussian_spatial.pt"


class LinearFirstLayer:
    """`SpatialCore.sequence` with the read's first conv layer kept as state and moved by each write.

    The state beside the map is `a1`, the first layer's pre-activation of the map alone (its
    bias included), zero-padded by one cell so that every 3×3 window fits: [N, 32, H+2, W+2].
    The cell plane, when the read has one, is added at read time, as its own kernel at p.
    """

    def __init__(self, core: SpatialCore):
        self.core = core
        h, w = core.grid
        conv = core.read[0]
        self.bias = conv.bias
        self.map_kernel = conv.weight[:, : core.channels]  # [32, C, 3, 3]
        # an input change at (i, j) moves output (i + 1 - ky, j + 1 - kx): the kernel, flipped, is the window
        self.map_window = self.map_kernel.flip(2, 3)
        self.plane_window = conv.weight[:, core.channels].flip(1, 2) if core.read_position else None  # [32, 3, 3]
        rows, cols = torch.meshgrid(torch.arange(3), torch.arange(3), indexing="ij")
        offsets = (rows * (w + 2) + cols).reshape(-1)  # the window's 9 cells in the padded frame, from its corner
        cells = torch.arange(h * w)
        self.windows = (cells // w) * (w + 2) + cells % w + offsets[:, None]  # [9, H*W]: cell p's window, corner at p

    def initial_a1(self, z: torch.Tensor) -> torch.Tensor:
        return F.pad(F.conv2d(z, self.map_kernel, self.bias, padding=1), (1, 1, 1, 1))

    def place(self, frame: torch.Tensor, window: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
        """frame [N, 32, H+2, W+2] + window [N, 32, 3, 3] put around each env's cell (a new tensor)."""
        n, out = window.shape[:2]
        index = self.windows[:, cells].T[:, None, :].expand(n, out, 9)
        return frame.flatten(2).scatter_add(2, index, window.reshape(n, out, 9)).view_as(frame)

    def pre_activation(self, a1: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
        if self.plane_window is not None:
            a1 = self.place(a1, self.plane_window.expand(len(cells), -1, -1, -1), cells)
        return a1[:, :, 1:-1, 1:-1]

    def write(self, a1: torch.Tensor, delta: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
        """a1 after z(p) += delta [N, C]: the outer product of delta with the kernel, around p."""
        return self.place(a1, torch.einsum("ocij,nc->noij", self.map_window, delta), cells)

    def sequence(self, y, positions, episode_starts, state):
        """The same arguments and outputs as `SpatialCore.sequence`; the state is (z, a1), a1 None to build it."""
        core = self.core
        h, w = core.grid
        t_steps, n = episode_starts.shape
        cells = positions[..., 0] * w + positions[..., 1]
        here = F.one_hot(cells, h * w).to(y.dtype)
        q = core.position(here)
        first, feature_dim = core.write[0], y.shape[-1]
        read_dim = first.in_features - feature_dim - core.channels
        w_rho = first.weight[:, feature_dim : feature_dim + read_dim]
        w_z = first.weight[:, feature_dim + read_dim :]
        pre_y = F.linear(y, first.weight[:, :feature_dim], first.bias)
        z, a1 = state
        a1 = self.initial_a1(z) if a1 is None else a1
        rows = torch.arange(n)
        rest = core.read[1:]
        out = []
        for t in range(t_steps):
            keep = (~episode_starts[t]).to(z.dtype)[:, None, None, None]
            z = z * keep
            a1 = a1 * keep + (1.0 - keep) * self.bias[None, :, None, None]  # a zeroed map's first layer is its bias
            plane = here[t].view(n, 1, h, w)
            rho = rest(self.pre_activation(a1, cells[t]))
            z_here = z.flatten(2)[rows, :, cells[t]]
            omega = core.write[3](core.write[2](F.relu(pre_y[t] + F.linear(rho, w_rho) + F.linear(z_here, w_z))))
            z = z * (1.0 - plane) + omega[:, :, None, None] * plane
            a1 = self.write(a1, omega - z_here, cells[t])
            out.append(torch.cat([rho, omega], dim=1))
        return torch.cat([torch.stack(out), q], dim=2), (z, a1)


def trajectory(core: SpatialCore, t_steps: int, n: int, seed: int):
    """Inputs shaped as a rollout's: features, a random walk over the grid, a few episode starts, a written map."""
    g = torch.Generator().manual_seed(seed)
    h, w = core.grid
    y = torch.relu(torch.randn(t_steps, n, 512, generator=g))
    moves = torch.tensor([[-1, 0], [1, 0], [0, -1], [0, 1], [0, 0]])[torch.randint(0, 5, (t_steps, n), generator=g)]
    start = torch.stack([torch.randint(0, h, (n,), generator=g), torch.randint(0, w, (n,), generator=g)], 1)
    positions = (start + moves.cumsum(0)).clamp_min(0).minimum(torch.tensor([h - 1, w - 1]))
    starts = torch.rand(t_steps, n, generator=g) < 0.05
    starts[0] = False
    with torch.no_grad():  # a map some steps into episodes, so that the written cells are not all zero
        _, (z,) = core.sequence(y, positions, torch.zeros_like(starts), core.initial_state(n))
    return y, positions, starts, z


def check_exact(core: SpatialCore, t_steps: int, n: int) -> dict:
    """Outputs, final map and every gradient (weights and the start map) of the linear version against the
    real module. Tolerance is fp32's: each tensor within 1e-5 relative plus 1e-6 of its largest entry
    (about 8 float32 ulps of it)."""
    y, positions, starts, z0 = trajectory(core, t_steps, n, seed=1)
    weights = torch.randn(t_steps, n, core.out_dim, generator=torch.Generator().manual_seed(2))

    def run(module, sequence, dtype, linear_state):
        module.zero_grad()
        z = z0.to(dtype).clone().requires_grad_()
        out, state = sequence(y.to(dtype), positions, starts, (z, None) if linear_state else (z,))
        (out * weights.to(dtype)).sum().backward()
        return {"output": out.detach(), "map": state[0].detach(), "map_grad": z.grad,
                **{f"grad {k}": p.grad.clone() for k, p in module.named_parameters()}}

    real = run(core, core.sequence, torch.float32, False)
    linear = run(core, LinearFirstLayer(core).sequence, torch.float32, True)

    def relative_gap(a: dict, b: dict) -> float:  # the largest gap of any tensor, over that tensor's largest entry
        return max(((a[k].double() - b[k].double()).abs().max() / b[k].double().abs().max().clamp_min(1e-30)).item() for k in b)

    exact = all(torch.allclose(linear[k], real[k], rtol=1e-5, atol=1e-6 * real[k].abs().max().item()) for k in real)
    return {"exact": exact, "tensors": len(real), "relative_gap_to_module": relative_gap(linear, real)}


def median_seconds(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = clock()
        fn()
        times.append(clock() - t)
    return statistics.median(times)


def time_linearity(core: SpatialCore, args: argparse.Namespace) -> dict:
    """(a): per env step at the rollout's batch, and per env step of the update's forward + backward."""
    lever = LinearFirstLayer(core)
    t_steps, n, mb = args.num_steps, args.num_envs, args.num_envs // args.num_minibatches
    y, positions, starts, z0 = trajectory(core, t_steps, n, seed=3)
    h, w = core.grid
    read_ins = []
    with torch.no_grad():
        z = z0
        for t in range(t_steps):  # the first layer's real inputs, for its recompute alone
            z = z * (~starts[t]).to(z.dtype)[:, None, None, None]
            plane = F.one_hot(positions[t, :, 0] * w + positions[t, :, 1], h * w).float().view(n, 1, h, w)
            read_ins.append(torch.cat([z, plane], 1) if core.read_position else z.clone())
    deltas = torch.randn(t_steps, n, core.channels)
    cells = positions[..., 0] * w + positions[..., 1]
    a1 = lever.initial_a1(z0)

    def first_layer_recompute():
        for t in range(t_steps):
            core.read[0](read_ins[t])

    def first_layer_linear():
        frame = a1
        for t in range(t_steps):
            frame = lever.write(frame, deltas[t], cells[t])
            lever.pre_activation(frame, cells[t])

    def read_full():
        for t in range(t_steps):
            core.read(read_ins[t])

    def read_linear():
        frame = a1
        for t in range(t_steps):
            frame = lever.write(frame, deltas[t], cells[t])
            core.read[1:](lever.pre_activation(frame, cells[t]))

    def core_steps(sequence, state):
        def steps():
            carried = state
            for t in range(t_steps):
                _, carried = sequence(y[t : t + 1], positions[t : t + 1], starts[t : t + 1], carried)
        return steps

    ys, ps, ss, zs = y[:, :mb], positions[:, :mb], starts[:, :mb], z0[:mb]

    def update_pass(sequence, state):
        def forward_backward():
            core.zero_grad()
            out, _ = sequence(ys, ps, ss, state)
            out.sum().backward()
        return forward_backward

    timed = {
        "first_layer_recompute": first_layer_recompute, "first_layer_linear": first_layer_linear,
        "read": read_full, "read_linear": read_linear,
        "core_step": core_steps(core.sequence, (z0,)), "core_step_linear": core_steps(lever.sequence, (z0, a1)),
        "update_sequence": update_pass(core.sequence, (zs,)), "update_sequence_linear": update_pass(lever.sequence, (zs, None)),
    }
    seconds = {name: [] for name in timed}
    for repeat in range(args.repeats + 1):  # interleaved, so that the machine's load moves both sides alike
        for name, fn in timed.items():
            with torch.set_grad_enabled(name.startswith("update")):  # the rollout's steps run without autograd
                took = median_seconds(fn, 1)
            if repeat:  # the first pass warms oneDNN's kernels up
                seconds[name].append(took)
    ms = {name: 1e3 * statistics.median(v) / t_steps for name, v in seconds.items()}  # per env step
    return {
        "ms_per_step": {k: round(v, 4) for k, v in ms.items()},
        "first_layer_speedup": round(ms["first_layer_recompute"] / ms["first_layer_linear"], 2),
        "read_speedup": round(ms["read"] / ms["read_linear"], 2),
        "core_step_speedup": round(ms["core_step"] / ms["core_step_linear"], 2),
        "update_speedup": round(ms["update_sequence"] / ms["update_sequence_linear"], 2),
    }


def reuse_reads(args: argparse.Namespace) -> dict:
    """(b): a real rollout and update from the shipped weights, the reads recorded by a hook on the read CNN."""
    checkpoint = load_checkpoint(SHIPPED)
    config = ppo.PPOConfig(
        env="gaussian", agent="spatial", seed=0, num_envs=args.num_envs, num_steps=args.num_steps, num_minibatches=args.num_minibatches,
        update_epochs=args.epochs, threads=1, device="cpu", read_position=args.read_position,
        map_channels=checkpoint["config"]["map_channels"], learning_rate=checkpoint["config"]["learning_rate"],
        gamma=checkpoint["config"]["gamma"],
    )
    spec = make_spec(config.env)
    torch.manual_seed(config.seed)
    agent = make_agent("spatial", spec.grid, **config.arch())
    copied = ppo.warm_start(agent, SHIPPED)
    trained = len(copied) == len(agent.state_dict())  # with --read-position the first layer stays random
    optimizer = torch.optim.Adam(agent.parameters(), lr=config.learning_rate, eps=1e-5)
    engine = SearchEngine(spec, config.num_envs, seed=config.seed)
    rollout = ppo.Rollout(config, spec, engine, agent, ppo.RewardNormalizer(config.num_envs, config.gamma), torch.device("cpu"))
    storage = ppo.Storage(config.num_steps, config.num_envs, torch.device("cpu"))

    reads: list[torch.Tensor] = []
    spans: list[float] = []

    def started(*_args) -> None:
        spans.append(-clock())

    def ended(_module, _inputs, out: torch.Tensor) -> None:  # returns None, so the read's output stands
        spans.append(spans.pop() + clock())
        reads.append(out.detach().clone())

    hooks = [agent.core.read.register_forward_pre_hook(started), agent.core.read.register_forward_hook(ended)]
    rollout.collect(storage)  # warm-up: the engine's first scenes and oneDNN's first kernels
    t = clock()
    rollout.collect(storage)
    rollout_s = clock() - t
    rollout_reads = torch.stack(reads[-config.num_steps :])  # no truncation this early: one read per step
    advantages, returns = ppo.compute_gae(storage.rewards, storage.values, storage.dones, rollout.next_value(),
                                          config.gamma, config.gae_lambda)

    mb = torch.randperm(config.num_envs)[: config.envs_per_minibatch]
    forwards, read_spans = [], []
    for _ in range(args.repeats):  # the same forward each time: the weights have not moved yet
        reads.clear()
        spans.clear()
        t = clock()
        agent.forward_sequence(storage.images[:, mb], storage.positions[:, mb], storage.starts[:, mb],
                               tuple(s[mb] for s in storage.start_state), view_keys=storage.view_keys[:, mb])
        forwards.append(clock() - t)
        read_spans.append(sum(spans))
    forward_s, read_s = statistics.median(forwards), statistics.median(read_spans)
    recomputed = torch.stack(reads)
    for hook in hooks:
        hook.remove()
    bitwise = bool(torch.equal(recomputed, rollout_reads[:, mb]))
    gap = (recomputed - rollout_reads[:, mb]).abs().max().item()

    # the whole update that the first minibatch belongs to (it moves the weights, which timing does not mind)
    update_s = statistics.median(median_seconds(lambda: ppo.update(config, agent, optimizer, storage, advantages, returns), 1)
                                 for _ in range(3))
    return {
        "trained_weights": trained, "reads_bitwise_equal": bitwise, "max_abs_gap": gap,
        "first_minibatch_forward_ms": round(1e3 * forward_s, 2), "its_reads_ms": round(1e3 * read_s, 2),
        "update_ms": round(1e3 * update_s, 2), "rollout_ms": round(1e3 * rollout_s, 2),
        "read_share_of_first_forward": round(read_s / forward_s, 3), "saving_share_of_update": round(read_s / update_s, 3),
    }


def bf16_report() -> dict:
    """(c): what the CPU has, what native_bf16 decides, and whether bf16=True then runs float32 (the same bits)."""
    flags = set()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
                break
    native = encoder.native_bf16("cpu")
    torch.manual_seed(0)
    grid = make_spec("gaussian").grid
    plain = make_agent("spatial", grid).eval()
    autocast = make_agent("spatial", grid, bf16=True).eval()
    autocast.load_state_dict(plain.state_dict())
    image = torch.randint(0, 256, (8, 64, 64, 3), dtype=torch.uint8)
    position = torch.stack([torch.randint(0, size, (8,)) for size in grid], 1)
    start = torch.ones(8, dtype=torch.bool)
    with torch.no_grad():
        same = torch.equal(plain((image, position), plain.initial_state(8), start)[0],
                           autocast((image, position), autocast.initial_state(8), start)[0])
    return {
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "avx512_bf16_flag": "avx512_bf16" in flags, "amx_bf16_flag": "amx_bf16" in flags,
        "torch_avx512_bf16": bool(getattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)()),
        "torch_amx_tile": bool(getattr(torch.cpu, "_is_amx_tile_supported", lambda: False)()),
        "native_bf16": native, "bf16_true_runs": "bfloat16" if native else "float32",
        "bf16_true_equals_fp32_bitwise": same,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--num-steps", type=int, default=16)
    p.add_argument("--num-minibatches", type=int, default=4)
    p.add_argument("--epochs", type=int, default=2)
    p.add_argument("--repeats", type=int, default=5, help="timed passes per variant, interleaved; the median is kept")
    p.add_argument("--read-position", action="store_true", help="the read CNN also sees the cell plane (vsearch's default)")
    p.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                   help="time by the wall clock, or by this process's CPU time (steadier on a machine that other jobs share)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    torch.set_num_threads(1)
    global clock
    clock = time.process_time if args.clock == "cpu" else time.perf_counter

    core = make_agent("spatial", make_spec("gaussian").grid, read_position=args.read_position).core
    state = {k[len("core."):]: v.float() for k, v in load_checkpoint(SHIPPED)["state_dict"].items() if k.startswith("core.")}
    if not args.read_position:  # the shipped weights, the thesis's read
        core.load_state_dict(state)
    report = {
        "shape": {"num_envs": args.num_envs, "num_steps": args.num_steps, "num_minibatches": args.num_minibatches,
                  "epochs": args.epochs, "read_position": args.read_position},
        "linearity_exactness": check_exact(core, args.num_steps, args.num_envs // args.num_minibatches),
        "linearity": time_linearity(core, args),
        "reuse_reads": reuse_reads(args),
        "bf16": bf16_report(),
    }
    lin, r = report["linearity"]["ms_per_step"], report["reuse_reads"]
    # what (a) would save of one real iteration: every rollout step, and every step of every minibatch's sequence
    saved = args.num_steps * (lin["core_step"] - lin["core_step_linear"] + args.epochs * args.num_minibatches
                              * (lin["update_sequence"] - lin["update_sequence_linear"]))
    iteration = r["rollout_ms"] + r["update_ms"]
    report["linearity"]["projected_iteration_speedup"] = round(iteration / (iteration - saved), 3)
    exact = report["linearity_exactness"]["exact"]
    if args.json:
        print(json.dumps(report))
        sys.exit(0 if exact else 1)  # a lever that is not exact has no speed worth quoting
    print(f"spatial levers ({args.num_envs} envs × {args.num_steps} steps, {args.num_minibatches} minibatches, "
          f"{args.epochs} epochs, cell plane {'on' if args.read_position else 'off'}, 1 thread, {args.clock} clock)")
    ex = report["linearity_exactness"]
    print(f"(a) first-layer linearity: exact {ex['exact']} over {ex['tensors']} tensors "
          f"(largest gap {ex['relative_gap_to_module']:.1e} of a tensor's largest entry)")
    lin = report["linearity"]
    mb = args.num_envs // args.num_minibatches
    print(f"    ms per step: rollout rows at {args.num_envs} envs without autograd, update rows forward + backward at {mb} envs")
    for name, ms in lin["ms_per_step"].items():
        print(f"    {name:<24}{ms:>9.3f}")
    print(f"    first layer {lin['first_layer_speedup']:.2f}× its recompute; read {lin['read_speedup']:.2f}× SpatialCore.read; "
          f"core step {lin['core_step_speedup']:.2f}× SpatialCore.step; update {lin['update_speedup']:.2f}× SpatialCore.sequence")
    print(f"    one real iteration ({r['rollout_ms']} ms rollout + {r['update_ms']} ms update, from (b)) would run "
          f"{lin['projected_iteration_speedup']:.3f}× as fast")
    print(f"(b) rollout reads in the first minibatch: bit for bit {r['reads_bitwise_equal']} (max gap {r['max_abs_gap']:.2e}); "
          f"reads {r['its_reads_ms']} of its {r['first_minibatch_forward_ms']} ms forward ({r['read_share_of_first_forward']:.1%}); "
          f"at most {r['saving_share_of_update']:.1%} of the {r['update_ms']} ms update")
    b = report["bf16"]
    print(f"(c) bf16: capability {b['cpu_capability']}, avx512_bf16 {b['avx512_bf16_flag']}, amx_bf16 {b['amx_bf16_flag']}, "
          f"native_bf16 {b['native_bf16']}: bf16=True runs {b['bf16_true_runs']} (bitwise equal to fp32: {b['bf16_true_equals_fp32_bitwise']})")
    sys.exit(0 if exact else 1)


if __name__ == "__main__":
    main()
