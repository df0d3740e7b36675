"""Training throughput: our recurrent PPO against sb3-contrib's RecurrentPPO, side by side.

Both train on the gaussian env with the same network (Nature CNN → 512, then one
LSTM(128) over [y, onehot(row), onehot(col)], linear heads), the same PPO
hyper-parameters and the same number of PPO iterations, on the same threads. Ours
steps the batched engine; sb3 steps our gymnasium env through its DummyVecEnv. A step
is one env step; SPS counts rollout and update together, from the first rollout on
(set-up such as building the model and the first scenes is left out on both sides). Ours is also split into
rollout and update. The spatial agent has no sb3 peer, so its ratio is against sb3's
temporal agent, the cheapest recurrent PPO that sb3-contrib offers. Every row is measured
twice, in fp32 and with the encoder (and the spatial read CNN) under bfloat16 autocast,
the setting the shipped policies train with (float32 where the CPU lacks native bf16);
the sb3 peer stays fp32. The `spatial-read-only` row times the spatial read CNN's work
alone, which no exact speed-up removes: an upper bound on the spatial agent's SPS here.

    python benchmarks/train_throughput.py [--json] [--iterations 3] [--num-envs 16] [--num-steps 128]

The defaults are Table 3.1's shape scaled down (long sequences, 3 epochs, minibatches of
whole env sequences). The campaign's own shape (scripts/campaign.sh) is
`--num-envs 64 --num-steps 16 --num-minibatches 4 --epochs 2 --iterations 6`.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import torch

from vsearch_core.agents.ppo import PPOConfig, train


def ours(agent: str, args: argparse.Namespace, bf16: bool = False) -> dict:
    config = PPOConfig(
        env="gaussian", agent=agent, seed=0, num_envs=args.num_envs, num_steps=args.num_steps,
        num_minibatches=args.num_minibatches, update_epochs=args.epochs, total_timesteps=args.iterations * args.num_envs * args.num_steps,
        threads=args.threads, device="cpu", checkpoint_every=10**9, bf16=bf16,
    )
    rollout = update = 0.0

    def tally(stats: dict) -> None:
        nonlocal rollout, update
        rollout += stats["rollout_s"]
        update += stats["update_s"]

    with tempfile.TemporaryDirectory() as out:
        train(config, out, on_iteration=tally)
    steps = config.num_iterations * config.batch_size
    return {"sps": steps / (rollout + update), "rollout_sps": steps / rollout, "update_sps": steps / update, "steps": steps}


def sb3(args: argparse.Namespace) -> dict:
    import gymnasium as gym
    from sb3_contrib import RecurrentPPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    import vsearch_core.envs  # noqa: F401  registers vsearch/*

    class Timer(BaseCallback):
        def __init__(self):
            super().__init__()
            self.rollout = 0.0
            self._t = self.first = 0.0

        def _on_rollout_start(self) -> None:
            self._t = time.perf_counter()
            self.first = self.first or self._t

        def _on_rollout_end(self) -> None:
            self.rollout += time.perf_counter() - self._t

        def _on_step(self) -> bool:
            return True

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
    timer = Timer()
    model.learn(total_timesteps=args.iterations * batch, callback=timer)
    wall = time.perf_counter() - timer.first  # from the first rollout on, as for ours: set-up is not PPO
    steps = model.num_timesteps
    return {"sps": steps / wall, "rollout_sps": steps / timer.rollout, "update_sps": steps / (wall - timer.rollout), "steps": steps}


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
    rollout = update = 0.0
    for _ in range(args.iterations):
        t = time.perf_counter()
        with torch.no_grad():
            for step in range(args.num_steps):
                core.read(rollout_maps[step])
        rollout += time.perf_counter() - t
        t = time.perf_counter()
        for _ in range(args.epochs * args.num_minibatches):
            torch.stack([core.read(update_maps[step]) for step in range(args.num_steps)]).sum().backward()
        update += time.perf_counter() - t
    steps = args.iterations * envs * args.num_steps
    return {"sps": steps / (rollout + update), "rollout_sps": steps / rollout, "update_sps": steps / update, "steps": steps}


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
    args = p.parse_args()
    torch.set_num_threads(args.threads)

    rows = []
    peer = None if args.no_sb3 else sb3(args)
    # every row against the same fp32 sb3 temporal peer, measured in this run
    measured = [("temporal", ours("temporal", args), peer), ("spatial", ours("spatial", args), peer),
                ("spatial-read-only", read_cnn_bound(args), peer)]
    if not args.no_bf16:
        measured += [("temporal-bf16", ours("temporal", args, bf16=True), peer), ("spatial-bf16", ours("spatial", args, bf16=True), peer)]
    for agent, mine, theirs in measured:
        rows.append({
            "agent": agent,
            "ours_sps": round(mine["sps"], 1),
            "sb3_sps": None if theirs is None else round(theirs["sps"], 1),
            "ratio": None if theirs is None else round(mine["sps"] / theirs["sps"], 2),
            "ours_rollout_sps": round(mine["rollout_sps"], 1),
            "ours_update_sps": round(mine["update_sps"], 1),
            "sb3_rollout_sps": None if theirs is None else round(theirs["rollout_sps"], 1),
            "sb3_update_sps": None if theirs is None else round(theirs["update_sps"], 1),
        })
    if args.json:
        print(json.dumps(rows))
        return
    cfg = f"gaussian, {args.num_envs} envs × {args.num_steps} steps, {args.epochs} epochs, {args.num_minibatches} minibatches, {args.iterations} iterations, {args.threads} thread(s)"
    print(f"training throughput ({cfg}); env steps per second")
    print("ratio = ours / sb3-contrib RecurrentPPO (temporal, fp32); bars: temporal >= 3, spatial >= 2")
    print("spatial-read-only: the spatial read CNN's work alone (fp32), an upper bound on any exact spatial trainer here")
    print(f"{'agent':<18}{'ours':>9}{'rollout':>9}{'update':>9}{'sb3':>9}{'rollout':>9}{'update':>9}{'ratio':>8}")
    for r in rows:
        fmt = lambda v: "-" if v is None else f"{v:.0f}"  # noqa: E731
        print(f"{r['agent']:<18}{r['ours_sps']:>9.0f}{r['ours_rollout_sps']:>9.0f}{r['ours_update_sps']:>9.0f}"
              f"{fmt(r['sb3_sps']):>9}{fmt(r['sb3_rollout_sps']):>9}{fmt(r['sb3_update_sps']):>9}"
              f"{'-' if r['ratio'] is None else format(r['ratio'], '.2f'):>8}")


if __name__ == "__main__":
    main()
