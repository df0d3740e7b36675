"""Recurrent PPO on the batched search engine, in the CleanRL way: one file, top to bottom.

Order of one iteration, as in the paper:
  1. storage tensors of shape (steps, envs), plus the recurrent state at the rollout start;
  2. the rollout, stepping `SearchEngine` directly (no gym wrapper, no autoreset);
  3. GAE in reverse, bootstrapping from V(final obs) on truncation, never on termination;
  4. epochs over sequence minibatches split by environment: each minibatch replays its
     envs' whole segment from the stored start state, so memories are rebuilt exactly.
Defaults are Table 3.1 of the thesis (docs/RULES.md §6); the config lives in `config.py` so that the
`vsearch` command can list its flags without importing torch.
"""

from __future__ import annotations

import csv
import json
import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from ..engine import SearchEngine
from ..envs.specs import SpecError, make_spec, validation_levels
from .actor_critic import ActorCritic, State, make_agent
from .checkpoint import agent_from_checkpoint, load_checkpoint, save_checkpoint
from .config import PPOConfig


class RewardNormalizer:
    """Scales rewards by the running std of each env's discounted return (gym's NormalizeReward)."""

    def __init__(self, num_envs: int, gamma: float, epsilon: float = 1e-8):
        self.gamma, self.epsilon = gamma, epsilon
        self.returns = np.zeros(num_envs)
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def __call__(self, reward: np.ndarray, done: np.ndarray) -> np.ndarray:
        self.returns = self.returns * self.gamma + reward
        self._update(self.returns)
        self.returns[done] = 0.0
        return reward / np.sqrt(self.var + self.epsilon)

    def _update(self, x: np.ndarray) -> None:
        batch_mean, batch_var, n = float(x.mean()), float(x.var()), x.size
        delta, total = batch_mean - self.mean, self.count + n
        self.mean += delta * n / total
        self.var = (self.var * self.count + batch_var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def state_dict(self) -> dict[str, Any]:
        return {"returns": torch.as_tensor(self.returns), "mean": self.mean, "var": self.var, "count": self.count}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.returns = state["returns"].numpy().copy()
        self.mean, self.var, self.count = state["mean"], state["var"], state["count"]


CSV_FIELDS = (
    "global_step", "iteration", "wall_s", "episodes", "episode_return", "episode_length", "success", "sps", "rollout_sps",
    "rollout_s", "update_s", "learning_rate", "value_loss", "policy_loss", "entropy", "approx_kl", "clipfrac",
    "explained_variance",
)
VALIDATION_FIELDS = (
    "global_step", "iteration", "wall_s", "sampled_spl", "sampled_success", "sampled_length",
    "argmax_spl", "argmax_success", "argmax_length",
)


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def warm_start(agent: ActorCritic, path: str | Path) -> list[str]:
    """Copy every tensor of a checkpoint whose name and shape fit (e.g. the encoder across envs)."""
    source = load_checkpoint(path)["state_dict"]
    own = agent.state_dict()
    fitting = {k: v.float() for k, v in source.items() if k in own and v.shape == own[k].shape}
    own.update(fitting)
    agent.load_state_dict(own)
    return sorted(fitting)


def _truncate_csv(path: Path, fields: tuple[str, ...], iteration: int) -> None:
    """Drop rows written after the checkpoint: the resumed run writes them again, identically."""
    if not path.is_file():
        return
    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["iteration"]) <= iteration]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def learning_rate_at(config: PPOConfig, iteration: int, schedule_iterations: int) -> float:
    """Constant, or linear to 0 over the iterations budgeted when the run started (never restarted)."""
    if not config.anneal_lr:
        return config.learning_rate
    return config.learning_rate * max(0.0, 1.0 - iteration / schedule_iterations)


class _StopFlag:
    """Set by SIGTERM/SIGINT; the loop finishes its iteration, checkpoints and returns."""

    def __init__(self) -> None:
        self.raised: int | None = None
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _StopFlag:
        if threading.current_thread() is threading.main_thread():  # signals reach the main thread only
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.raised is not None:  # a second press gives up at once
            raise KeyboardInterrupt
        self.raised = signum

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def validate(agent: ActorCritic, spec, engine: SearchEngine, levels: list[int]) -> dict[str, float]:
    """Score the agent on the validation levels: one sampled run and one argmax run."""
    from ..evaluation import play_episodes
    from ..metrics import run_metrics
    from .policy import make_trained_policy

    row: dict[str, float] = {}
    for mode, deterministic in (("sampled", False), ("argmax", True)):
        policy = make_trained_policy(agent, f"validation-{mode}", deterministic=deterministic, device=agent.actor.weight.device)
        records = play_episodes(engine, policy, levels, seed=0)
        m = run_metrics([r.success for r in records], [r.steps for r in records], [r.shortest for r in records])
        row.update({f"{mode}_spl": m.spl, f"{mode}_success": m.success, f"{mode}_length": m.length})
    agent.train()
    return row


class _NoTensorBoard:
    """Stands in for SummaryWriter when TensorBoard is not installed: progress.csv has it all."""

    def add_text(self, *_args: Any) -> None: ...

    def add_scalar(self, *_args: Any) -> None: ...

    def close(self) -> None: ...


def _tensorboard(log_dir: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # an install without vsearch[train]: CSV logs only
        import sys

        print("vsearch train: TensorBoard is not installed (pip install 'vsearch[train]'); writing progress.csv only",
              file=sys.stderr)
        return _NoTensorBoard()
    return SummaryWriter(str(log_dir))


class TrainResult(NamedTuple):
    agent: ActorCritic
    stats: dict[str, float]
    interrupted: bool  # stopped by a signal; checkpoint.pt holds the state to --resume from


def _select(state: State, index: torch.Tensor | slice) -> State:
    return tuple(s[index] for s in state)


def _tensor(array: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.array(array, copy=True))


def train(
    config: PPOConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
) -> TrainResult:
    """Train an agent; writes config.json, progress.csv, validation.csv, tb/, checkpoint.pt, best.pt, agent.pt.

    A resumed run continues exactly where checkpoint.pt left it: same episodes in flight,
    same recurrent state, optimiser, reward normaliser, RNGs and learning-rate schedule.
    """
    config.check()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if config.threads > 0:
        torch.set_num_threads(config.threads)
    device = resolve_device(config.device)
    spec = make_spec(config.env, config.grid)
    torch.manual_seed(config.seed)  # weights, action sampling, minibatch order; levels use the engine's own RNG

    agent = make_agent(config.agent, spec.grid, **config.arch()).to(device)
    optimizer = torch.optim.Adam(agent.parameters(), lr=config.learning_rate, eps=1e-5)
    normalizer = RewardNormalizer(config.num_envs, config.gamma)
    engine = SearchEngine(
        spec, config.num_envs, train_levels=config.train_levels, seed=config.seed,
        pool_capacity=config.pool_capacity, scene_reuse=config.scene_reuse,
    )
    n_envs, t_steps = config.num_envs, config.num_steps
    checkpoint_path = out / "checkpoint.pt"
    global_step, start_iteration, wall_before = 0, 0, 0.0
    schedule_iterations = config.num_iterations  # fixed by the budget of the first part
    best_spl, last_validated = -math.inf, 0
    if config.init_from and not resume:
        warm_start(agent, config.init_from)

    carry = None
    if resume:
        ckpt = load_checkpoint(checkpoint_path, map_location="cpu")
        if "training" not in ckpt:
            raise SpecError(f"{checkpoint_path} holds no training state to resume from")
        agent.load_state_dict(agent_from_checkpoint(ckpt, device).state_dict())
        training = ckpt["training"]
        optimizer.load_state_dict(training["optimizer"])
        normalizer.load_state_dict(training["normalizer"])
        torch.set_rng_state(training["torch_rng"])
        global_step, start_iteration = int(ckpt["global_step"]), int(training["iteration"])
        schedule_iterations = int(training.get("schedule_iterations", schedule_iterations))
        wall_before = float(training.get("wall_s", 0.0))
        best_spl = float(training.get("best_spl", -math.inf))
        last_validated = int(training.get("last_validated", 0))
        if "engine" in training:
            engine.load_state_dict(training["engine"])
            carry = training["carry"]
        else:  # an old checkpoint: only the level RNG was kept, so episodes start afresh
            engine.rng.bit_generator.state = training["engine_rng"]
    (out / "config.json").write_text(json.dumps(asdict(config), indent=2))

    writer = _tensorboard(out / "tb")
    writer.add_text("config", "\n".join(f"|{k}|{v}|" for k, v in asdict(config).items()))

    def open_csv(name: str, fields: tuple[str, ...]):
        path = out / name
        if resume:
            _truncate_csv(path, fields, start_iteration)
        f = path.open("a" if resume else "w", newline="")
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        if f.tell() == 0:
            w.writeheader()
        return f, w

    csv_file, csv_writer = open_csv("progress.csv", CSV_FIELDS)
    val_file, val_writer = open_csv("validation.csv", VALIDATION_FIELDS)
    val_levels = validation_levels(config.validation_episodes) if config.validate_every > 0 else []
    val_engine: SearchEngine | None = None

    if carry is not None:
        image, position = carry["image"].numpy().copy(), carry["position"].numpy().copy()
        episode_start = carry["episode_start"].numpy().copy()
        episode_return = carry["episode_return"].numpy().copy()
        state = tuple(s.to(device) for s in carry["state"])
    else:
        image, position = engine.reset()
        episode_start = np.ones(n_envs, dtype=bool)
        episode_return = np.zeros(n_envs)
        state = agent.initial_state(n_envs, device)

    def save(iteration: int, wall_s: float) -> None:
        training = {
            "optimizer": optimizer.state_dict(),
            "normalizer": normalizer.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "engine": engine.state_dict(),
            "carry": {
                "image": _tensor(image), "position": _tensor(position),
                "episode_start": _tensor(episode_start), "episode_return": _tensor(episode_return),
                "state": [s.detach().cpu().clone() for s in state],
            },
            "iteration": iteration,
            "schedule_iterations": schedule_iterations,
            "wall_s": wall_s,
            "best_spl": best_spl,
            "last_validated": last_validated,
        }
        save_checkpoint(
            checkpoint_path, agent, env=spec.name, train_levels=config.train_levels, config=asdict(config),
            global_step=global_step, training=training,
        )

    # 1. storage, (steps, envs)
    images = torch.zeros((t_steps, n_envs, 64, 64, 3), dtype=torch.uint8, device=device)
    positions = torch.zeros((t_steps, n_envs, 2), dtype=torch.int64, device=device)
    view_keys = torch.zeros((t_steps, n_envs), dtype=torch.int64, device=device)  # one id per distinct view
    starts = torch.zeros((t_steps, n_envs), dtype=torch.bool, device=device)
    actions = torch.zeros((t_steps, n_envs), dtype=torch.int64, device=device)
    logprobs = torch.zeros((t_steps, n_envs), device=device)
    rewards = torch.zeros((t_steps, n_envs), device=device)
    dones = torch.zeros((t_steps, n_envs), device=device)
    values = torch.zeros((t_steps, n_envs), device=device)
    cells = spec.grid[0] * spec.grid[1]

    stats: dict[str, float] = {}
    session_start = last_save = time.perf_counter()
    interrupted = False
    iteration = start_iteration
    with _StopFlag() as stop:
        for iteration in range(start_iteration, config.num_iterations):
            optimizer.param_groups[0]["lr"] = learning_rate_at(config, iteration, schedule_iterations)
            rollout_state = tuple(s.clone() for s in state)
            finished_returns, finished_lengths, finished_success = [], [], []

            # 2. rollout
            t0 = time.perf_counter()
            for step in range(t_steps):
                global_step += n_envs
                images[step] = torch.as_tensor(image, device=device)
                positions[step] = torch.as_tensor(position, device=device)
                view_keys[step] = torch.as_tensor(engine.level * cells + position[:, 0] * spec.grid[1] + position[:, 1], device=device)
                starts[step] = torch.as_tensor(episode_start, device=device)
                with torch.no_grad():
                    logits, value, state = agent((images[step], positions[step]), state, starts[step])
                    dist = torch.distributions.Categorical(logits=logits)
                    action = dist.sample()
                actions[step], logprobs[step], values[step] = action, dist.log_prob(action), value

                result = engine.step(action.cpu().numpy())
                done = result.terminated | result.truncated
                reward = normalizer(result.reward, done) if config.norm_reward else result.reward.astype(np.float64)
                if result.truncated.any():  # the episode was cut, not over: bootstrap from V(final obs)
                    with torch.no_grad():
                        final_obs = (torch.as_tensor(result.image, device=device), torch.as_tensor(result.position, device=device))
                        _, final_value, _ = agent(final_obs, state, torch.zeros(n_envs, dtype=torch.bool, device=device))
                    reward = reward + config.gamma * final_value.cpu().numpy() * result.truncated
                rewards[step] = torch.as_tensor(reward, dtype=torch.float32, device=device)
                dones[step] = torch.as_tensor(done, dtype=torch.float32, device=device)

                episode_return += result.reward
                if done.any():
                    finished_returns += episode_return[done].tolist()
                    finished_lengths += engine.steps[done].tolist()
                    finished_success += result.terminated[done].tolist()
                    episode_return[done] = 0.0
                    image, position = engine.reset(mask=done)
                else:
                    image, position = result.image, result.position
                episode_start = done
            rollout_time = time.perf_counter() - t0

            # 3. GAE, in reverse
            t1 = time.perf_counter()
            with torch.no_grad():
                next_obs = (torch.as_tensor(image, device=device), torch.as_tensor(position, device=device))
                _, next_value, _ = agent(next_obs, state, torch.as_tensor(episode_start, device=device))
                advantages = torch.zeros_like(rewards)
                last_gae = torch.zeros(n_envs, device=device)
                for t in reversed(range(t_steps)):
                    next_nonterminal = 1.0 - dones[t]
                    next_values = next_value if t == t_steps - 1 else values[t + 1]
                    delta = rewards[t] + config.gamma * next_values * next_nonterminal - values[t]
                    last_gae = delta + config.gamma * config.gae_lambda * next_nonterminal * last_gae
                    advantages[t] = last_gae
                returns = advantages + values

            # 4. epochs over sequence minibatches split by environment
            env_order = np.arange(n_envs)
            clipfracs, approx_kl = [], torch.tensor(0.0)
            pg_loss = v_loss = entropy_loss = torch.tensor(0.0)
            for _epoch in range(config.update_epochs):
                env_order = env_order[torch.randperm(n_envs).numpy()]
                for first in range(0, n_envs, config.envs_per_minibatch):
                    mb = torch.as_tensor(env_order[first : first + config.envs_per_minibatch], device=device)
                    new_logits, new_value, _ = agent.forward_sequence(
                        images[:, mb], positions[:, mb], starts[:, mb], _select(rollout_state, mb), view_keys=view_keys[:, mb]
                    )
                    loss, pg_loss, v_loss, entropy_loss, approx_kl, clipfrac = ppo_loss(
                        config, new_logits, new_value, actions[:, mb], logprobs[:, mb], advantages[:, mb], returns[:, mb], values[:, mb]
                    )
                    clipfracs.append(clipfrac)
                    optimizer.zero_grad()
                    loss.backward()
                    nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
                    optimizer.step()
                if config.target_kl is not None and approx_kl > config.target_kl:
                    break
            update_time = time.perf_counter() - t1

            wall_s = wall_before + time.perf_counter() - session_start
            y_pred, y_true = values.flatten().cpu().numpy(), returns.flatten().cpu().numpy()
            var_y = np.var(y_true)
            explained_var = float("nan") if var_y == 0 else float(1 - np.var(y_true - y_pred) / var_y)
            stats = {
                "global_step": global_step,
                "iteration": iteration + 1,
                "wall_s": round(wall_s, 2),
                "episodes": len(finished_lengths),
                "episode_return": float(np.mean(finished_returns)) if finished_returns else float("nan"),
                "episode_length": float(np.mean(finished_lengths)) if finished_lengths else float("nan"),
                "success": float(np.mean(finished_success)) if finished_success else float("nan"),
                "sps": config.batch_size / (rollout_time + update_time),
                "rollout_sps": config.batch_size / rollout_time,
                "rollout_s": rollout_time,
                "update_s": update_time,
                "learning_rate": optimizer.param_groups[0]["lr"],
                "value_loss": v_loss.item(),
                "policy_loss": pg_loss.item(),
                "entropy": entropy_loss.item(),
                "approx_kl": approx_kl.item(),
                "clipfrac": float(np.mean(clipfracs)) if clipfracs else 0.0,
                "explained_variance": explained_var,
            }
            csv_writer.writerow(stats)
            csv_file.flush()
            for key in ("episode_return", "episode_length", "success", "learning_rate"):
                if not np.isnan(stats[key]):
                    writer.add_scalar(f"charts/{key}", stats[key], global_step)
            writer.add_scalar("charts/SPS", stats["sps"], global_step)
            for key in ("rollout_sps", "rollout_s", "update_s"):
                writer.add_scalar(f"time/{key}", stats[key], global_step)
            for key in ("value_loss", "policy_loss", "entropy", "approx_kl", "clipfrac", "explained_variance"):
                writer.add_scalar(f"losses/{key}", stats[key], global_step)

            last = iteration + 1 == config.num_iterations
            if val_levels and (global_step - last_validated >= config.validate_every or last):
                if val_engine is None:  # the pool keeps the validation scenes between scores
                    val_engine = SearchEngine(spec, len(val_levels), pool_capacity=len(val_levels) + 1)
                row = validate(agent, spec, val_engine, val_levels)
                last_validated = global_step
                val_writer.writerow({"global_step": global_step, "iteration": iteration + 1, "wall_s": round(wall_s, 2), **row})
                val_file.flush()
                for key, value in row.items():
                    writer.add_scalar(f"validation/{key}", value, global_step)
                if row["sampled_spl"] > best_spl:
                    best_spl = row["sampled_spl"]
                    save_checkpoint(out / "best.pt", agent, env=spec.name, train_levels=config.train_levels,
                                    config=asdict(config), global_step=global_step)
                stats.update(row)

            stopping = stop.raised is not None
            due = (iteration + 1) % config.checkpoint_every == 0 or time.perf_counter() - last_save >= 60 * config.checkpoint_minutes
            if last or due or stopping:
                save(iteration + 1, wall_s)
                last_save = time.perf_counter()
            if on_iteration is not None:
                on_iteration(stats)
            if stopping and not last:
                interrupted = True
                break

    if not interrupted:
        save_checkpoint(out / "agent.pt", agent, env=spec.name, train_levels=config.train_levels,
                        config=asdict(config), global_step=global_step)
    writer.close()
    csv_file.close()
    val_file.close()
    return TrainResult(agent, stats, interrupted)


def ppo_loss(config: PPOConfig, logits, value, actions, old_logprobs, advantages, returns, old_values):
    """The clipped PPO objective of one minibatch; returns (loss, pg, v, entropy, approx_kl, clipfrac)."""
    dist = torch.distributions.Categorical(logits=logits)
    new_logprob = dist.log_prob(actions)
    log_ratio = new_logprob - old_logprobs
    ratio = log_ratio.exp()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - log_ratio).mean()
        clipfrac = ((ratio - 1.0).abs() > config.clip_coef).float().mean().item()
    if config.norm_adv:
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    pg_loss = torch.max(-advantages * ratio, -advantages * ratio.clamp(1 - config.clip_coef, 1 + config.clip_coef)).mean()
    if config.clip_vloss:
        v_clipped = old_values + (value - old_values).clamp(-config.clip_coef, config.clip_coef)
        v_loss = 0.5 * torch.max((value - returns) ** 2, (v_clipped - returns) ** 2).mean()
    else:
        v_loss = 0.5 * ((value - returns) ** 2).mean()
    entropy_loss = dist.entropy().mean()
    loss = pg_loss - config.ent_coef * entropy_loss + config.vf_coef * v_loss
    return loss, pg_loss, v_loss, entropy_loss, approx_kl, clipfrac
