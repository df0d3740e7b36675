"""Training throughput: our recurrent PPO against sb3-contrib's RecurrentPPO, side by side.

Both train on the gaussian env with the same network (Nature CNN → 512, then one
LSTM(128) over [y, onehot(row), onehot(col)], linear heads), the same PPO
hyper-parameters and the same number of PPO iterations, on the same threads. Ours
steps the batched engine; sb3 steps our gymnasium env through its DummyVecEnv. A step
is one env step; SPS counts rollout and update together, from the first rollout on
(set-up such as building the model and the first scenes is left out on both sides). Ours is also split into
rollout and update. The spatial agent has no sb3 peer, so its ratio is against sb3's
temporal agent, the cheapest recurrent PPO that sb3-contrib offers. Every row is measured
twice, in fp32 (what every run trains in) and with the encoder (and the spatial read CNN)
under bfloat16 autocast where the CPU has it natively (`train(bf16_where_native=True)`, the
lever the campaign declines: docs/PERFORMANCE.md); the sb3 peer stays fp32. The `spatial-read-only` row times the spatial read CNN's work
alone, which no exact speed-up removes: an upper bound on the spatial agent's SPS here.

    python benchmarks/train_throughput.py [--json] [--iterations 3] [--num-envs 16] [--num-steps 128]
    python benchmarks/train_throughput.py --init-from shipped [--no-sb3] ...   # random and trained regimes

`--init-from shipped` (or checkpoint paths, one per agent kind) measures two regimes side by
side: both trainers from random weights, then both from trained ones (ours through
PPOConfig.init_from, sb3 with the same temporal tensors copied into its policy, every one
checked). A trained policy revisits less, so fewer of its views repeat and the encoder's
de-duplication saves less: each row also gives the share of distinct views per rollout
(distinct (level, cell) keys, as `Storage.view_keys`, over num_envs × num_steps; sb3's
read from its envs' engines between steps, outside its timed span). In this mode every agent takes its checkpoint's architecture
in both regimes (the shipped gaussian spatial reads the map without the cell plane), and
the rows are fp32. `--clock cpu` times both sides by their process's CPU time instead of the
wall clock (one torch thread each): on a machine that other jobs share, that counts each
trainer's own work, not its turns at the CPU.

The defaults are Table 3.1's shape scaled down (long sequences, 3 epochs, minibatches of
whole env sequences). The campaign's own shape (scripts/campaign.sh) is
`--num-envs 64 --num-steps 16 --num-minibatches 4 --epochs 2 --iterations 6`.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from vsearch_core.agents import ppo
from vsearch_core.agents.actor_critic import make_agent
from vsearch_core.agents.checkpoint import load_checkpoint
from vsearch_core.agents.encoder import native_bf16
from vsearch_core.agents.ppo import PPOConfig, train, warm_start
from vsearch_core.envs.specs import make_spec

SHIPPED = Path(__file__).resolve().parents[1] / "vsearch_core" / "agents" / "shipped"
ARCH_FIELDS = ("map_channels", "read_position")  # the PPOConfig fields that shape a spatial agent


def distinct_share(keys: np.ndarray) -> float:
    """Distinct views over all views of one rollout: what the encoder's de-duplication leaves to run."""
    return len(np.unique(keys)) / keys.size


def ours(agent: str, args: argparse.Namespace, bf16: bool = False, init_from: str | None = None, arch: dict | None = None) -> dict:
    config = PPOConfig(
        env="gaussian", agent=agent, seed=0, num_envs=args.num_envs, num_steps=args.num_steps,
        num_minibatches=args.num_minibatches, update_epochs=args.epochs, total_timesteps=args.iterations * args.num_envs * args.num_steps,
        threads=args.threads, device="cpu", checkpoint_every=10**9, bf16=bf16, init_from=init_from, **(arch or {}),
    )
    if init_from is not None:  # warm_start copies what fits by name and shape: here that must be everything
        probe = make_agent(agent, make_spec(config.env, config.grid).grid, **config.arch())
        copied = warm_start(probe, init_from)
        missing = sorted(set(probe.state_dict()) - set(copied))
        assert not missing, f"{init_from} leaves {missing} of the {agent} agent untrained"
    keys: list[torch.Tensor] = []
    spent = {"rollout": 0.0, "update": 0.0}  # CPU seconds, for --clock cpu
    collect, gae, ppo_update = ppo.Rollout.collect, ppo.compute_gae, ppo.update

    def timed(part: str, fn):
        def run(*a, **kw):
            t = time.process_time()
            try:
                return fn(*a, **kw)
            finally:
                spent[part] += time.process_time() - t
        return run

    def recording_collect(self, storage):  # one small copy per rollout, next to nothing beside its steps
        finished = timed("rollout", collect)(self, storage)
        keys.append(storage.view_keys.clone())
        return finished

    wall = {"rollout": 0.0, "update": 0.0}

    def tally(stats: dict) -> None:
        wall["rollout"] += stats["rollout_s"]
        wall["update"] += stats["update_s"]

    # train's update time is compute_gae + update: the same two calls are CPU-timed here
    ppo.Rollout.collect, ppo.compute_gae, ppo.update = recording_collect, timed("update", gae), timed("update", ppo_update)
    try:
        with tempfile.TemporaryDirectory() as out:
            train(config, out, on_iteration=tally, bf16_where_native=bf16)
    finally:
        ppo.Rollout.collect, ppo.compute_gae, ppo.update = collect, gae, ppo_update
    rollout, update = (spent["rollout"], spent["update"]) if args.clock == "cpu" else (wall["rollout"], wall["update"])
    steps = config.num_iterations * config.batch_size
    return {"sps": steps / (rollout + update), "rollout_sps": steps / rollout, "update_sps": steps / update, "steps": steps,
            "distinct_views": float(np.mean([distinct_share(k.numpy()) for k in keys]))}


# our temporal agent's tensors → sb3's MultiInputLstmPolicy built as in `sb3` (CombinedExtractor with
# the Nature CNN on "image" and the one-hot "position", one shared LSTM, no MLP, linear heads)
SB3_NAMES = {
    **{f"encoder.convs.{i}.{t}": f"features_extractor.extractors.image.cnn.{i}.{t}" for i in (0, 2, 4) for t in ("weight", "bias")},
    **{f"encoder.fc.0.{t}": f"features_extractor.extractors.image.linear.0.{t}" for t in ("weight", "bias")},
    **{f"core.lstm.{t}_l0": f"lstm_actor.{t}_l0" for t in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")},
    **{f"actor.{t}": f"action_net.{t}" for t in ("weight", "bias")},
    **{f"critic.{t}": f"value_net.{t}" for t in ("weight", "bias")},
}


def copy_into_sb3(policy: torch.nn.Module, path: str) -> int:
    """Copy a temporal checkpoint's every tensor into sb3's policy; every policy parameter must be set."""
    source = load_checkpoint(path)["state_dict"]
    assert sorted(source) == sorted(SB3_NAMES), f"unmapped tensors: {sorted(set(source) ^ set(SB3_NAMES))}"
    params = dict(policy.named_parameters())  # a shared features extractor is listed once
    assert sorted(params) == sorted(SB3_NAMES.values()), f"sb3 tensors left random: {sorted(set(params) - set(SB3_NAMES.values()))}"
    with torch.no_grad():
        for ours_name, theirs_name in SB3_NAMES.items():
            assert params[theirs_name].shape == source[ours_name].shape, (ours_name, theirs_name)
            params[theirs_name].copy_(source[ours_name].float())
    return len(SB3_NAMES)


def check_same_policy(policy: torch.nn.Module, path: str) -> None:
    """The copied sb3 policy gives our agent's action probabilities and value on the same first views."""
    import gymnasium as gym

    agent = make_agent("temporal", make_spec("gaussian").grid)
    agent.load_state_dict({k: v.float() for k, v in load_checkpoint(path)["state_dict"].items()})
    env = gym.make("vsearch/Gaussian-v0")
    images, positions = zip(*(env.reset(seed=seed)[0].values() for seed in range(4)))
    image, position = torch.as_tensor(np.stack(images)), torch.as_tensor(np.stack(positions))
    starts = torch.ones(4, dtype=torch.bool)
    with torch.no_grad():
        logits, value, _ = agent((image, position), agent.initial_state(4), starts)
        obs = {"image": image.permute(0, 3, 1, 2).contiguous(), "position": position}  # VecTransposeImage's CHW
        zeros = torch.zeros(1, 4, agent.core.hidden)
        dist, _ = policy.get_distribution(obs, (zeros, zeros), starts.float())
        theirs = policy.predict_values(obs, (zeros, zeros), starts.float()).squeeze(-1)
    assert torch.allclose(dist.distribution.probs, logits.softmax(-1), atol=1e-5), "sb3's copy acts differently"
    assert torch.allclose(theirs, value, atol=1e-4), "sb3's copy values differently"


def sb3(args: argparse.Namespace, init_from: str | None = None) -> dict:
    import gymnasium as gym
    from sb3_contrib import RecurrentPPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    import vsearch_core.envs  # noqa: F401  registers vsearch/*

    height, width = make_spec("gaussian").grid
    clock = time.process_time if args.clock == "cpu" else time.perf_counter

    class Timer(BaseCallback):
        """Rollout time, and each rollout's distinct views, keyed as ours (level × cells + cell), outside the timed span."""

        def __init__(self):
            super().__init__()
            self.rollout = self.keying = 0.0
            self._t = self.first = 0.0
            self.keys: list[np.ndarray] = []
            self.shares: list[float] = []

        def _view_keys(self) -> None:  # the views the envs show now: the next step's observations
            t = clock()
            engines = [e.unwrapped.engine for e in self.training_env.unwrapped.envs]
            self.keys.append(np.array([(e.level[0] * height + e.position[0, 0]) * width + e.position[0, 1] for e in engines]))
            self.keying += clock() - t

        def _on_rollout_start(self) -> None:
            self._t = clock()
            self.first = self.first or self._t
            self.keys = []
            self._view_keys()

        def _on_step(self) -> bool:
            self._view_keys()
            return True

        def _on_rollout_end(self) -> None:
            self.rollout += clock() - self._t
            self.shares.append(distinct_share(np.stack(self.keys[: args.num_steps])))

    from stable_baselines3.common.torch_layers import CombinedExtractor

    class Extractor(CombinedExtractor):
        """sb3's NatureCNN + one-hot position, with the feature size as a plain int (MultiDiscrete gives int64)."""

        def __init__(self, observation_space, cnn_output_dim: int = 512):
            super().__init__(observation_space, cnn_output_dim=cnn_output_dim)
            self._features_dim = int(self._features_dim)

    env = make_vec_env(lambda: gym.make("vsearch/Gaussian-v0"), n_envs=args.num_envs, seed=0, vec_env_cls=DummyVecEnv)
    batch = args.num_envs * args.num_steps
    model = RecurrentPPO(
        "MultiInputLstmPolicy", env, n_steps=args.num_steps, batch_size=batch // args.num_minibatches, n_epochs=args.epochs,
        learning_rate=5e-4, gamma=0.999, gae_lambda=0.95, clip_range=0.2, ent_coef=0.01, vf_coef=0.5, max_grad_norm=0.5,
        policy_kwargs=dict(
            features_extractor_class=Extractor, features_extractor_kwargs=dict(cnn_output_dim=512), lstm_hidden_size=128, n_lstm_layers=1,
            shared_lstm=True, enable_critic_lstm=False, net_arch=[], optimizer_kwargs=dict(eps=1e-5),
        ),
        device="cpu", seed=0, verbose=0,
    )
    if init_from is not None:
        copy_into_sb3(model.policy, init_from)
        check_same_policy(model.policy, init_from)
    timer = Timer()
    model.learn(total_timesteps=args.iterations * batch, callback=timer)
    wall = clock() - timer.first - timer.keying  # from the first rollout on, as for ours: set-up is not PPO
    steps = model.num_timesteps
    rollout = timer.rollout - timer.keying
    return {"sps": steps / wall, "rollout_sps": steps / rollout, "update_sps": steps / (wall - rollout), "steps": steps,
            "distinct_views": float(np.mean(timer.shares))}


def read_cnn_bound(args: argparse.Namespace) -> dict:
    """The spatial read CNN's own work in this shape and nothing else, so an upper bound on
    any exact spatial trainer's SPS here: one forward per env step in the rollout (batch
    num_envs, no grad), then per epoch and minibatch one forward per step at the
    minibatch's batch and one backward. The map changes at every step, so these forwards
    cannot be batched over time. Gradients reach the weights only, not back through the
    map as in training, so the real cost is higher still."""
    from vsearch_core.agents.spatial import SpatialCore
    from vsearch_core.envs.specs import make_spec

    grid = make_spec("gaussian").grid
    core = SpatialCore(grid, read_position=True)  # PPOConfig's default, as in the spatial rows
    read_in = core.read[0].in_channels
    envs, mb = args.num_envs, args.num_envs // args.num_minibatches
    rollout_maps = torch.randn(args.num_steps, envs, read_in, *grid)
    update_maps = torch.randn(args.num_steps, mb, read_in, *grid)
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    rollout = update = 0.0
    for _ in range(args.iterations):
        t = clock()
        with torch.no_grad():
            for step in range(args.num_steps):
                core.read(rollout_maps[step])
        rollout += clock() - t
        t = clock()
        for _ in range(args.epochs * args.num_minibatches):
            torch.stack([core.read(update_maps[step]) for step in range(args.num_steps)]).sum().backward()
        update += clock() - t
    steps = args.iterations * envs * args.num_steps
    return {"sps": steps / (rollout + update), "rollout_sps": steps / rollout, "update_sps": steps / update, "steps": steps}


def trained_checkpoints(init_from: list[str]) -> dict[str, str]:
    """--init-from's values → {agent kind: checkpoint path}; "shipped" is the shipped gaussian pair."""
    paths = [str(SHIPPED / f"gaussian_{kind}.pt") for kind in ("temporal", "spatial")] if init_from == ["shipped"] else init_from
    return {load_checkpoint(path)["kind"]: path for path in paths}


def checkpoint_arch(path: str) -> dict:
    """The PPOConfig fields that shape the checkpoint's agent, so that every tensor fits."""
    config = load_checkpoint(path)["config"]
    return {name: config[name] for name in ARCH_FIELDS if name in config}


def regimes(args: argparse.Namespace) -> list[dict]:
    """Both trainers from random weights, then from the trained ones, every agent in its checkpoint's shape:
    fp32, and ours again under bf16 autocast where the CPU has it natively (unless --no-bf16)."""
    trained = trained_checkpoints(args.init_from)
    rows = []
    for regime in ("random", "trained"):
        temporal = trained.get("temporal")
        peer = None if args.no_sb3 else sb3(args, init_from=temporal if regime == "trained" else None)
        for agent, path in trained.items():
            arch = checkpoint_arch(path) if agent == "spatial" else {}
            mine = ours(agent, args, init_from=path if regime == "trained" else None, arch=arch)
            rows.append({"regime": regime, "agent": agent, **row(mine, peer),
                         "ours_distinct_views": round(mine["distinct_views"], 3),
                         "sb3_distinct_views": None if peer is None else round(peer["distinct_views"], 3)})
            if not args.no_bf16:  # lever (c): the same trainer under bf16 autocast where the CPU has it
                half = ours(agent, args, bf16=True, init_from=path if regime == "trained" else None, arch=arch)
                rows.append({"regime": regime, "agent": f"{agent}-bf16", **row(half, peer),
                             "bf16_x_fp32": round(half["sps"] / mine["sps"], 2),
                             "ours_distinct_views": round(half["distinct_views"], 3), "sb3_distinct_views": None})
    return rows


def row(mine: dict, theirs: dict | None) -> dict:
    return {
        "ours_sps": round(mine["sps"], 1),
        "sb3_sps": None if theirs is None else round(theirs["sps"], 1),
        "ratio": None if theirs is None else round(mine["sps"] / theirs["sps"], 2),
        "ours_rollout_sps": round(mine["rollout_sps"], 1),
        "ours_update_sps": round(mine["update_sps"], 1),
        "sb3_rollout_sps": None if theirs is None else round(theirs["rollout_sps"], 1),
        "sb3_update_sps": None if theirs is None else round(theirs["update_sps"], 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print only a JSON list of {agent, ours_sps, sb3_sps, ratio}")
    p.add_argument("--iterations", type=int, default=3, help="PPO iterations per side")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--num-steps", type=int, default=128)
    p.add_argument("--num-minibatches", type=int, default=2, help="minibatches per epoch (ours: whole env sequences)")
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--threads", type=int, default=1, help="torch threads for both sides")
    p.add_argument("--no-sb3", action="store_true", help="skip the sb3-contrib peer")
    p.add_argument("--no-bf16", action="store_true", help="skip the rows with the encoder under bfloat16 autocast")
    p.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                   help="time by the wall clock, or by the process's CPU time (steadier on a machine that other jobs share)")
    p.add_argument("--init-from", nargs="+", metavar="shipped|CHECKPOINT",
                   help="measure the random and the trained regime: from the shipped gaussian weights, or these checkpoints (one per kind)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    fmt = lambda v: "-" if v is None else f"{v:.0f}"  # noqa: E731
    cfg = f"gaussian, {args.num_envs} envs × {args.num_steps} steps, {args.epochs} epochs, {args.num_minibatches} minibatches, {args.iterations} iterations, {args.threads} thread(s)"

    if args.init_from:
        rows = regimes(args)
        if args.json:
            print(json.dumps(rows))
            return
        native = "native" if native_bf16("cpu") else "emulated, so float32"
        print(f"training throughput by regime ({cfg}); env steps per {args.clock} second; -bf16 rows: bf16 {native}, "
              f"x fp32 = against the fp32 row above it")
        print("ratio = ours / sb3-contrib RecurrentPPO (temporal, same regime); distinct = distinct views / views per rollout")
        print(f"{'regime':<9}{'agent':<15}{'ours':>8}{'rollout':>9}{'update':>9}{'sb3':>8}{'ratio':>7}{'distinct':>10}{'sb3 dist.':>10}{'x fp32':>8}")
        for r in rows:
            print(f"{r['regime']:<9}{r['agent']:<15}{r['ours_sps']:>8.0f}{r['ours_rollout_sps']:>9.0f}{r['ours_update_sps']:>9.0f}"
                  f"{fmt(r['sb3_sps']):>8}{'-' if r['ratio'] is None else format(r['ratio'], '.2f'):>7}"
                  f"{r['ours_distinct_views']:>10.3f}{'-' if r['sb3_distinct_views'] is None else format(r['sb3_distinct_views'], '.3f'):>10}"
                  f"{'-' if r.get('bf16_x_fp32') is None else format(r['bf16_x_fp32'], '.2f'):>8}")
        return

    peer = None if args.no_sb3 else sb3(args)
    # every row against the same fp32 sb3 temporal peer, measured in this run
    measured = [("temporal", ours("temporal", args), peer), ("spatial", ours("spatial", args), peer),
                ("spatial-read-only", read_cnn_bound(args), peer)]
    if not args.no_bf16:
        measured += [("temporal-bf16", ours("temporal", args, bf16=True), peer), ("spatial-bf16", ours("spatial", args, bf16=True), peer)]
    rows = [{"agent": agent, **row(mine, theirs)} for agent, mine, theirs in measured]
    if args.json:
        print(json.dumps(rows))
        return
    print(f"training throughput ({cfg}); env steps per second")
    print("ratio = ours / sb3-contrib RecurrentPPO (temporal, fp32); bars: temporal >= 3, spatial >= 2")
    print("spatial-read-only: the spatial read CNN's work alone (fp32), an upper bound on any exact spatial trainer here")
    print(f"{'agent':<18}{'ours':>9}{'rollout':>9}{'update':>9}{'sb3':>9}{'rollout':>9}{'update':>9}{'ratio':>8}")
    for r in rows:
        print(f"{r['agent']:<18}{r['ours_sps']:>9.0f}{r['ours_rollout_sps']:>9.0f}{r['ours_update_sps']:>9.0f}"
              f"{fmt(r['sb3_sps']):>9}{fmt(r['sb3_rollout_sps']):>9}{fmt(r['sb3_update_sps']):>9}"
              f"{'-' if r['ratio'] is None else format(r['ratio'], '.2f'):>8}")


if __name__ == "__main__":
    main()
