"""Recurrent PPO on the batched search engine, in the CleanRL order.

`train` is one loop; each iteration, as in the paper:
  1. `Storage`: tensors of shape (steps, envs), plus the recurrent state at the rollout start;
  2. `Rollout.collect`, stepping `SearchEngine` directly (no gym wrapper, no autoreset);
  3. `compute_gae`, in reverse, bootstrapping from V(final obs) on truncation, never on termination;
  4. `update`: epochs over sequence minibatches split by environment: each minibatch replays its
     envs' whole segment from the stored start state, so memories are rebuilt exactly.
What is not PPO sits in `training_run.py`: the checkpoint (`Checkpointer`), the logs
(`RunLogger`) and the stop signal (`StopFlag`). Defaults are Table 3.1 of the thesis
(docs/RULES.md §6); the config lives in `config.py` so that the `vsearch` command can list its
flags without importing torch.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from ..engine import SearchEngine
from ..envs.specs import EnvSpec, make_spec, validation_levels
from .actor_critic import ActorCritic, State, make_agent
from .checkpoint import load_checkpoint
from .config import PPOConfig
from .encoder import float32_only
from .training_run import Checkpointer, RunLogger, RunState, StopFlag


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


def learning_rate_at(config: PPOConfig, iteration: int, schedule_iterations: int) -> float:
    """Constant, or linear to 0 over the iterations budgeted when the run started (never restarted)."""
    if not config.anneal_lr:
        return config.learning_rate
    return config.learning_rate * max(0.0, 1.0 - iteration / schedule_iterations)


class TrainResult(NamedTuple):
    agent: ActorCritic
    stats: dict[str, float]
    interrupted: bool  # stopped by a signal; checkpoint.pt holds the state to --resume from


def train(
    config: PPOConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
    bf16_where_native: bool = False,
) -> TrainResult:
    """Train an agent; writes config.json, progress.csv, validation.csv, pieces.csv, tb/, checkpoint.pt, best.pt, agent.pt.

    A resumed run continues exactly where checkpoint.pt left it: same episodes in flight,
    same recurrent state, optimiser, reward normaliser, RNGs and learning-rate schedule.

    Training runs float32 on every CPU, whatever `config.bf16` says: a run's pieces land on
    machines drawn by chance, and bfloat16 where one had it natively would make a run's
    arithmetic depend on the draw (it changed one resumed run's mid-run: docs/PERFORMANCE.md). `bf16_where_native` lets the throughput benchmark
    time the autocast lever with the real trainer; it is not a setting a run keeps.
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
    if config.init_from and not resume:
        warm_start(agent, config.init_from)
    checkpointer = Checkpointer(out, config, spec, agent, optimizer, normalizer, engine)
    run, carry = checkpointer.load(device) if resume else (RunState(schedule_iterations=config.num_iterations), None)
    rollout = Rollout(config, spec, engine, agent, normalizer, device, carry)
    storage = Storage(config.num_steps, config.num_envs, device)  # 1. storage, (steps, envs)
    validation = _Validation(config, spec)

    stats: dict[str, float] = {}
    interrupted = False
    wall_before, session_start = run.wall_s, time.perf_counter()
    arithmetic = contextlib.nullcontext() if bf16_where_native else float32_only()
    with RunLogger(out, config, resume=resume, iterations_done=run.iteration) as logger, StopFlag() as stop, arithmetic:
        logger.piece(run, device)
        for iteration in range(run.iteration, config.num_iterations):
            optimizer.param_groups[0]["lr"] = learning_rate_at(config, iteration, run.schedule_iterations)
            t0 = time.perf_counter()
            episodes = rollout.collect(storage)  # 2. the rollout
            run.global_step += config.batch_size
            rollout_time = time.perf_counter() - t0

            t1 = time.perf_counter()
            advantages, returns = compute_gae(  # 3. GAE, in reverse
                storage.rewards, storage.values, storage.dones, rollout.next_value(), config.gamma, config.gae_lambda)
            losses = update(config, agent, optimizer, storage, advantages, returns)  # 4. epochs over sequence minibatches
            update_time = time.perf_counter() - t1

            run.iteration, run.wall_s = iteration + 1, wall_before + time.perf_counter() - session_start
            stats = {
                "global_step": run.global_step, "iteration": run.iteration, "wall_s": round(run.wall_s, 2),
                **episodes.means(), "sps": config.batch_size / (rollout_time + update_time),
                "rollout_sps": config.batch_size / rollout_time, "rollout_s": rollout_time, "update_s": update_time,
                "learning_rate": optimizer.param_groups[0]["lr"], **losses._asdict(),
                "explained_variance": explained_variance(storage.values, returns),
            }
            logger.iteration(stats)

            last = run.iteration == config.num_iterations
            if validation.due(run, last):
                row = validation.score(agent)
                run.last_validated = run.global_step
                logger.validation(run, row)
                if row["sampled_spl"] > run.best_spl:
                    run.best_spl = row["sampled_spl"]
                    checkpointer.save_weights("best.pt", run.global_step)
                stats.update(row)

            stopping = stop.raised is not None
            if last or stopping or checkpointer.due(run):
                checkpointer.save(run, rollout.state_dict())
            if on_iteration is not None:
                on_iteration(stats)
            if stopping and not last:
                interrupted = True
                break
        if not interrupted:
            checkpointer.save_weights("agent.pt", run.global_step)
    return TrainResult(agent, stats, interrupted)


class Storage:
    """One rollout's tensors, each of shape (steps, envs), and the recurrent state it started from."""

    def __init__(self, t_steps: int, n_envs: int, device: torch.device):
        shape = (t_steps, n_envs)
        self.images = torch.zeros((*shape, 64, 64, 3), dtype=torch.uint8, device=device)
        self.positions = torch.zeros((*shape, 2), dtype=torch.int64, device=device)
        self.view_keys = torch.zeros(shape, dtype=torch.int64, device=device)  # one id per distinct view
        self.starts = torch.zeros(shape, dtype=torch.bool, device=device)
        self.actions = torch.zeros(shape, dtype=torch.int64, device=device)
        self.logprobs = torch.zeros(shape, device=device)
        self.rewards = torch.zeros(shape, device=device)
        self.dones = torch.zeros(shape, device=device)
        self.values = torch.zeros(shape, device=device)
        self.start_state: State = ()


class FinishedEpisodes(NamedTuple):
    """The episodes that ended during one rollout."""

    returns: list[float]
    lengths: list[int]
    success: list[bool]

    def means(self) -> dict[str, float]:
        mean = lambda values: float(np.mean(values)) if values else float("nan")  # noqa: E731
        return {"episodes": len(self.lengths), "episode_return": mean(self.returns),
                "episode_length": mean(self.lengths), "success": mean(self.success)}


class Rollout:
    """Steps `SearchEngine` directly (no gym wrapper, no autoreset); carries episodes in flight between iterations."""

    def __init__(self, config: PPOConfig, spec: EnvSpec, engine: SearchEngine, agent: ActorCritic, normalizer: RewardNormalizer,
                 device: torch.device, carry: dict[str, Any] | None = None):
        self.config, self.spec, self.engine, self.agent, self.normalizer, self.device = config, spec, engine, agent, normalizer, device
        if carry is not None:
            self.image, self.position = carry["image"].numpy().copy(), carry["position"].numpy().copy()
            self.episode_start = carry["episode_start"].numpy().copy()
            self.episode_return = carry["episode_return"].numpy().copy()
            self.state = tuple(s.to(device) for s in carry["state"])
        else:
            self.image, self.position = engine.reset()
            self.episode_start = np.ones(config.num_envs, dtype=bool)
            self.episode_return = np.zeros(config.num_envs)
            self.state = agent.initial_state(config.num_envs, device)

    def state_dict(self) -> dict[str, Any]:
        """The episodes in flight, as checkpoint.pt's "carry"."""
        return {
            "image": _tensor(self.image), "position": _tensor(self.position),
            "episode_start": _tensor(self.episode_start), "episode_return": _tensor(self.episode_return),
            "state": [s.detach().cpu().clone() for s in self.state],
        }

    def collect(self, storage: Storage) -> FinishedEpisodes:
        """Fill storage with `num_steps` steps of every env; a truncated step's reward carries gamma * V(final obs)."""
        config, engine, agent, device = self.config, self.engine, self.agent, self.device
        n_envs, width = config.num_envs, self.spec.grid[1]
        cells = self.spec.grid[0] * width
        storage.start_state = tuple(s.clone() for s in self.state)
        finished = FinishedEpisodes([], [], [])
        for step in range(config.num_steps):
            storage.images[step] = torch.as_tensor(self.image, device=device)
            storage.positions[step] = torch.as_tensor(self.position, device=device)
            storage.view_keys[step] = torch.as_tensor(engine.level * cells + self.position[:, 0] * width + self.position[:, 1], device=device)
            storage.starts[step] = torch.as_tensor(self.episode_start, device=device)
            with torch.no_grad():
                logits, value, self.state = agent((storage.images[step], storage.positions[step]), self.state, storage.starts[step])
                dist = torch.distributions.Categorical(logits=logits)
                action = dist.sample()
            storage.actions[step], storage.logprobs[step], storage.values[step] = action, dist.log_prob(action), value

            result = engine.step(action.cpu().numpy())
            done = result.terminated | result.truncated
            reward = self.normalizer(result.reward, done) if config.norm_reward else result.reward.astype(np.float64)
            if result.truncated.any():  # the episode was cut, not over: bootstrap from V(final obs)
                with torch.no_grad():
                    final_obs = (torch.as_tensor(result.image, device=device), torch.as_tensor(result.position, device=device))
                    _, final_value, _ = agent(final_obs, self.state, torch.zeros(n_envs, dtype=torch.bool, device=device))
                reward = reward + config.gamma * final_value.cpu().numpy() * result.truncated
            storage.rewards[step] = torch.as_tensor(reward, dtype=torch.float32, device=device)
            storage.dones[step] = torch.as_tensor(done, dtype=torch.float32, device=device)

            self.episode_return += result.reward
            if done.any():
                finished.returns.extend(self.episode_return[done].tolist())
                finished.lengths.extend(engine.steps[done].tolist())
                finished.success.extend(result.terminated[done].tolist())
                self.episode_return[done] = 0.0
                self.image, self.position = engine.reset(mask=done)
            else:
                self.image, self.position = result.image, result.position
            self.episode_start = done
        return finished

    def next_value(self) -> torch.Tensor:
        """V of the observation after the rollout, which GAE bootstraps the last step from."""
        with torch.no_grad():
            next_obs = (torch.as_tensor(self.image, device=self.device), torch.as_tensor(self.position, device=self.device))
            _, value, _ = self.agent(next_obs, self.state, torch.as_tensor(self.episode_start, device=self.device))
        return value


def compute_gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, next_value: torch.Tensor,
                gamma: float, gae_lambda: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Generalised advantage estimates and returns of (steps, envs) tensors, computed in reverse.

    dones[t] = 1 ends the episode at step t: nothing flows back across it. A truncated step
    is done too; its bootstrap, gamma * V(final obs), is already in its reward (`Rollout.collect`).
    """
    t_steps = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    last_gae = torch.zeros_like(rewards[0])
    for t in reversed(range(t_steps)):
        next_nonterminal = 1.0 - dones[t]
        next_values = next_value if t == t_steps - 1 else values[t + 1]
        delta = rewards[t] + gamma * next_values * next_nonterminal - values[t]
        last_gae = delta + gamma * gae_lambda * next_nonterminal * last_gae
        advantages[t] = last_gae
    return advantages, advantages + values


class LossStats(NamedTuple):
    """The last minibatch's losses of an update, the mean clip fraction over all of them, and how many
    minibatch steps the update took (fewer than epochs × minibatches where `target_kl` ended it)."""

    value_loss: float
    policy_loss: float
    entropy: float
    approx_kl: float
    clipfrac: float
    minibatch_steps: int


def update(config: PPOConfig, agent: ActorCritic, optimizer: torch.optim.Optimizer, storage: Storage,
           advantages: torch.Tensor, returns: torch.Tensor) -> LossStats:
    """Epochs over minibatches of whole env sequences, each replayed from the rollout's start state.

    Replaying an env's whole segment rebuilds its memory exactly as the rollout had it.
    With `target_kl`, each minibatch's approximate KL to the rollout's policy is read before
    its step, and the update ends there once it exceeds the bound (the check SB3 makes): the
    steps already taken stay, and no further one compounds them. The first minibatch replays
    the rollout's policy (exactly, to float rounding), so its KL is ~0 and one step is always taken.
    """
    n_envs, size = config.num_envs, config.envs_per_minibatch
    env_order = np.arange(n_envs)
    clipfracs, approx_kl, steps = [], torch.tensor(0.0), 0
    pg_loss = v_loss = entropy_loss = torch.tensor(0.0)
    for _epoch in range(config.update_epochs):
        env_order = env_order[torch.randperm(n_envs).numpy()]
        for first in range(0, n_envs, size):
            mb = torch.as_tensor(env_order[first : first + size], device=storage.actions.device)
            new_logits, new_value, _ = agent.forward_sequence(
                storage.images[:, mb], storage.positions[:, mb], storage.starts[:, mb], _select(storage.start_state, mb),
                view_keys=storage.view_keys[:, mb],
            )
            loss, pg_loss, v_loss, entropy_loss, approx_kl, clipfrac = ppo_loss(
                config, new_logits, new_value, storage.actions[:, mb], storage.logprobs[:, mb], advantages[:, mb],
                returns[:, mb], storage.values[:, mb],
            )
            if config.target_kl is not None and approx_kl > config.target_kl:
                return _loss_stats(v_loss, pg_loss, entropy_loss, approx_kl, clipfracs, steps)
            clipfracs.append(clipfrac)
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), config.max_grad_norm)
            optimizer.step()
            steps += 1
    return _loss_stats(v_loss, pg_loss, entropy_loss, approx_kl, clipfracs, steps)


def _loss_stats(v_loss, pg_loss, entropy_loss, approx_kl, clipfracs: list[float], steps: int) -> LossStats:
    return LossStats(v_loss.item(), pg_loss.item(), entropy_loss.item(), approx_kl.item(),
                     float(np.mean(clipfracs)) if clipfracs else 0.0, steps)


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


def explained_variance(values: torch.Tensor, returns: torch.Tensor) -> float:
    """1 - Var(returns - values) / Var(returns); NaN when the returns do not vary."""
    y_pred, y_true = values.flatten().cpu().numpy(), returns.flatten().cpu().numpy()
    var_y = np.var(y_true)
    return float("nan") if var_y == 0 else float(1 - np.var(y_true - y_pred) / var_y)


def validate(agent: ActorCritic, spec: EnvSpec, engine: SearchEngine, levels: list[int]) -> dict[str, float]:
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


class _Validation:
    """Scores the agent on the validation levels every `validate_every` steps and after the last iteration."""

    def __init__(self, config: PPOConfig, spec: EnvSpec):
        self.every, self.spec = config.validate_every, spec
        self.levels = validation_levels(config.validation_episodes) if config.validate_every > 0 else []
        self._engine: SearchEngine | None = None

    def due(self, run: RunState, last: bool) -> bool:
        return bool(self.levels) and (run.global_step - run.last_validated >= self.every or last)

    def score(self, agent: ActorCritic) -> dict[str, float]:
        """The validation scores, then the memory's health on the first HEALTH_LEVELS of those levels
        (`vsearch campaign health`'s figures), so that a run's collapse shows in validation.csv."""
        from .health import HEALTH_LEVELS, measure

        if self._engine is None:  # the pools keep the validation scenes between scores
            self._engine = SearchEngine(self.spec, len(self.levels), pool_capacity=len(self.levels) + 1)
            self._health_levels = validation_levels(HEALTH_LEVELS)
            self._health_engine = SearchEngine(self.spec, HEALTH_LEVELS, pool_capacity=HEALTH_LEVELS + 1)
        row = validate(agent, self.spec, self._engine, self.levels)
        h = measure(agent, self.spec, self._health_levels, engine=self._health_engine)
        return row | {f"health_{key}": getattr(h, key) for key in HEALTH_FIGURES}


HEALTH_FIGURES = ("feature_mean", "live_units", "saturation", "policy_spread", "value_spread", "entropy")


def _select(state: State, index: torch.Tensor | slice) -> State:
    return tuple(s[index] for s in state)


def _tensor(array: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.array(array, copy=True))
