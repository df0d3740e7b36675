"""Trained agents as `Policy` players for `evaluate`, the server and the viewer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..engine import SearcherView
from ..envs.specs import EnvSpec, SpecError
from .actor_critic import AGENT_KINDS, ActorCritic, State
from .checkpoint import agent_from_checkpoint, check_compatible, load_checkpoint
from .encoder import float32_only

SHIPPED_DIR = Path(__file__).parent / "shipped"


def shipped_path(env: str, kind: str) -> Path:
    return SHIPPED_DIR / f"{env}_{kind}.pt"


class TrainedPolicy:
    """Plays an ActorCritic: samples from its action distribution, or takes the argmax.

    The recurrent state lives here and is reset per episode through `episode_start`.
    """

    def __init__(self, agent: ActorCritic, name: str, *, deterministic: bool = False, device: str | torch.device = "cpu"):
        self.agent = agent.to(device).eval()
        self.name = name
        self.kind = agent.kind
        self.deterministic = deterministic
        self.device = torch.device(device)
        self.generator = torch.Generator(device=self.device)
        self.state: State | None = None

    def reset(self, searcher: SearcherView, seed: int | None = None) -> None:
        if tuple(searcher.spec.grid) != self.agent.grid:
            raise SpecError(f"{self.name} was trained on a {self.agent.grid} grid, not {searcher.spec.grid}")
        self.state = self.agent.initial_state(searcher.num_envs, self.device)
        self.generator.manual_seed(0 if seed is None else int(seed))

    # play_episodes may pass `active`: the network then runs on the episodes still playing only
    plays_a_subset = True
    # ... but on at least this many rows: torch's CPU kernels round a batch of 1-3 rows differently
    # from a larger one (measured on this machine; 4 and up are bit-equal), so the rows left at the
    # end of a batch are padded with finished ones (their actions and memory past their end are never read)
    SUBSET_FLOOR = 16

    @torch.no_grad()
    def act(self, searcher: SearcherView, image: np.ndarray, position: np.ndarray, episode_start: np.ndarray,
            active: np.ndarray | None = None) -> np.ndarray:
        """One action per episode. With `active` (a bool per episode), only those rows run through
        the network (with finished rows as padding up to SUBSET_FLOOR) and advance their memory; the
        others keep theirs and get an action drawn from a uniform stand-in. Every row still takes its
        own one draw from the generator, so the active rows' actions and memory are bit for bit those
        of a full-batch call (tests/test_agents.py checks it). The network runs float32 even where
        it trained under bfloat16 (`float32_only`), so a figure does not move with the CPU."""
        with float32_only():
            return self._act(image, position, episode_start, active)

    def _act(self, image: np.ndarray, position: np.ndarray, episode_start: np.ndarray, active: np.ndarray | None) -> np.ndarray:
        if self.state is None or self.state[0].shape[0] != len(image):
            self.state = self.agent.initial_state(len(image), self.device)
        # CPU only: the draw-per-row and rounding checks were made on torch's CPU kernels
        if active is not None and self.device.type == "cpu" and len(image) > self.SUBSET_FLOOR and not np.all(active):
            rows = np.flatnonzero(active)
            if len(rows) < self.SUBSET_FLOOR:
                rows = np.sort(np.concatenate([rows, np.flatnonzero(~active)[: self.SUBSET_FLOOR - len(rows)]]))
            return self._act_on(rows, image, position, episode_start)
        obs = (torch.as_tensor(image, device=self.device), torch.as_tensor(position, device=self.device))
        start = torch.as_tensor(episode_start, dtype=torch.bool, device=self.device)
        logits, _, self.state = self.agent(obs, self.state, start)
        return self._choose(logits)

    def _act_on(self, rows: np.ndarray, image: np.ndarray, position: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
        idx = torch.as_tensor(rows, device=self.device)
        obs = (torch.as_tensor(image[rows], device=self.device), torch.as_tensor(position[rows], device=self.device))
        start = torch.as_tensor(episode_start[rows], dtype=torch.bool, device=self.device)
        sub_logits, _, sub_state = self.agent(obs, tuple(s[idx] for s in self.state), start)
        for full, part in zip(self.state, sub_state):
            full[idx] = part
        logits = torch.zeros((len(image), sub_logits.shape[1]), dtype=sub_logits.dtype, device=self.device)
        logits[idx] = sub_logits
        return self._choose(logits)

    def _choose(self, logits: torch.Tensor) -> np.ndarray:
        if self.deterministic:
            actions = logits.argmax(dim=1)
        else:
            actions = torch.multinomial(torch.softmax(logits, dim=1), 1, generator=self.generator).squeeze(1)
        return actions.cpu().numpy().astype(np.int64)


class SpatialPolicy(TrainedPolicy):
    """A TrainedPolicy whose map can be shown: `memory()` is the map after the latest write."""

    def memory(self) -> np.ndarray:
        if self.state is None:
            raise RuntimeError("call reset() first")
        return self.state[0].cpu().numpy()


def make_trained_policy(agent: ActorCritic, name: str, *, deterministic: bool = False, device: str | torch.device = "cpu") -> TrainedPolicy:
    """The right Policy class for the agent's kind (only the spatial one has `memory()`)."""
    cls = SpatialPolicy if agent.kind == "spatial" else TrainedPolicy
    return cls(agent, name, deterministic=deterministic, device=device)


def load_policy(name: str, spec: EnvSpec, deterministic: bool = False, device: str = "cpu") -> TrainedPolicy:
    """`temporal`/`spatial` (the shipped policy of this env) or a checkpoint path → a Policy."""
    if name in AGENT_KINDS:
        path = shipped_path(spec.name, name)
        if not path.is_file():
            raise SpecError(f"no shipped {name} policy for {spec.name} (expected {path}); train one with vsearch train")
        source = f"the shipped {spec.name} {name} policy"
    else:
        path = Path(name)
        source = f"checkpoint {path}"
    ckpt = load_checkpoint(path, map_location=device)
    check_compatible(ckpt, spec, source)
    agent = agent_from_checkpoint(ckpt, device)
    label = name if name in AGENT_KINDS else path.stem
    return make_trained_policy(agent, label, deterministic=deterministic, device=device)
