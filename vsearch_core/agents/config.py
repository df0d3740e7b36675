"""The PPO config: one flat typed dataclass, a one-line docstring under each field (its --help).

Kept free of torch so that building the `vsearch` parser stays fast.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from ..envs.specs import SpecError, make_spec
from .kinds import AGENT_KINDS


@dataclass
class PPOConfig:
    env: str = "gaussian"
    """which search environment (gaussian, terrain, camera)"""
    grid: int | tuple[int, int] | None = None
    """grid: N (N×N) or [H, W], as --grid takes everywhere; None is the env's default"""
    agent: str = "spatial"
    """memory core: temporal (LSTM) or spatial (feature map)"""
    total_timesteps: int = 25_000_000
    """env steps to train for, over all envs"""
    train_levels: int | None = None
    """training-set size N: levels are drawn from [0, N); None is unlimited"""
    seed: int = 1
    """seed of the weights, the level draws and the action sampling"""
    num_envs: int = 64
    """parallel episodes in the engine"""
    num_steps: int = 256
    """steps per env per rollout"""
    learning_rate: float = 5e-4
    """Adam learning rate (at the start, when annealed)"""
    anneal_lr: bool = False
    """decay the learning rate linearly to 0 over the budget given at the start (the reference run kept it constant)"""
    gamma: float = 0.999
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    num_minibatches: int = 8
    """minibatches per epoch, each a group of whole env sequences (64×256 / 2048 = 8)"""
    update_epochs: int = 3
    """epochs over the rollout per iteration"""
    norm_adv: bool = True
    """normalise advantages per minibatch"""
    clip_coef: float = 0.2
    """PPO surrogate clip"""
    clip_vloss: bool = True
    """clip the value loss as well"""
    ent_coef: float = 0.01
    """entropy bonus c2"""
    vf_coef: float = 0.5
    """value loss c1"""
    max_grad_norm: float = 0.5
    """global gradient-norm clip"""
    target_kl: float | None = None
    """end an update before a minibatch's step once that minibatch's approximate KL exceeds this; None never"""
    norm_reward: bool = True
    """divide rewards by a running std of the discounted return"""
    map_channels: int = 32
    """spatial agent: channels C of the feature map (thesis text 64, reference code 32)"""
    read_position: bool = True
    """spatial agent: give the read CNN the current cell as an extra input plane"""
    bf16: bool = False
    """build the agent for bfloat16 autocast of its encoder (and spatial read); training and play still run
    float32 on every CPU (ppo.train, TrainedPolicy.act), so older runs keep it only as their record"""
    scene_reuse: float = 0.0
    """probability that a reset reuses a cached scene instead of generating one"""
    pool_capacity: int | None = None
    """scenes kept generated (default 2×num_envs)"""
    init_from: str | None = None
    """warm-start from this checkpoint's weights (every tensor whose name and shape match)"""
    checkpoint_every: int = 10
    """iterations between checkpoints"""
    checkpoint_minutes: float = 5.0
    """also checkpoint whenever this many minutes have passed since the last one"""
    validate_every: int = 0
    """env steps between scores on the validation levels (0: never); the best one is kept as best.pt"""
    validation_episodes: int = 100
    """validation levels scored each time (a fixed range, apart from training and test levels)"""
    device: str = "auto"
    """torch device; auto picks CUDA when present"""
    threads: int = 0
    """torch CPU threads; 0 leaves torch's default"""
    recipe: str | None = None
    """the recipe file this run was started from (campaign/recipes/*.toml), kept as a record"""

    # derived in one place, right after parsing
    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def envs_per_minibatch(self) -> int:
        return self.num_envs // self.num_minibatches

    @property
    def num_iterations(self) -> int:
        return max(1, self.total_timesteps // self.batch_size)

    def __post_init__(self) -> None:
        # [H, W] from JSON or the CLI becomes a tuple, so that specs (cached by grid) take it
        if isinstance(self.grid, (list, tuple)):
            self.grid = self.grid[0] if self.grid[0] == self.grid[1] else (int(self.grid[0]), int(self.grid[1]))

    def check(self) -> None:
        if self.agent not in AGENT_KINDS:
            raise SpecError(f"--agent must be one of {AGENT_KINDS}, got {self.agent!r}")
        if self.num_envs < 1 or self.num_steps < 1:
            raise SpecError("--num-envs and --num-steps must be at least 1")
        if not 1 <= self.num_minibatches <= self.num_envs or self.num_envs % self.num_minibatches:
            raise SpecError(f"--num-minibatches ({self.num_minibatches}) must divide --num-envs ({self.num_envs})")
        if not 0 <= self.scene_reuse < 1:
            raise SpecError("--scene-reuse must be in [0, 1)")
        make_spec(self.env, self.grid)

    def arch(self) -> dict[str, Any]:
        arch: dict[str, Any] = {"bf16": True} if self.bf16 else {}
        if self.agent == "spatial":
            arch.update(channels=self.map_channels, read_position=self.read_position)
        return arch

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PPOConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in known})
