"""Turn an agent name (baseline, shipped policy or checkpoint path) into a playing Policy."""

from __future__ import annotations

from pathlib import Path

from .agents.kinds import AGENT_KINDS
from .baselines import BASELINES, make_baseline
from .envs.specs import EnvSpec, SpecError

TRAINED_KINDS = AGENT_KINDS  # the shipped policies: one per kind and env


def agent_names(spec: EnvSpec | None = None) -> list[str]:
    """Every name `make_policy` accepts for this env (baselines first)."""
    names = [n for n, cls in BASELINES.items() if spec is None or cls.envs is None or spec.name in cls.envs]
    return names + list(TRAINED_KINDS)


def make_policy(name: str, spec: EnvSpec, *, seed: int | None = None, deterministic: bool = False, device: str = "cpu"):
    """A baseline by name, the shipped `temporal`/`spatial` policy of this env, or a checkpoint file."""
    if name in BASELINES:
        policy = make_baseline(name, seed)
        if policy.envs is not None and spec.name not in policy.envs:
            raise SpecError(f"the {name} baseline only works on: {', '.join(policy.envs)}")
        return policy
    if name in TRAINED_KINDS or name.endswith(".pt") or Path(name).is_file():
        try:
            from .agents.policy import load_policy
        except ImportError as err:  # the agents package is optional until it lands
            raise SpecError(f"trained agents are not available in this install ({err})") from None
        return load_policy(name, spec, deterministic=deterministic, device=device)
    raise SpecError(f"unknown agent {name!r}; choose a baseline ({', '.join(BASELINES)}), temporal, spatial, or a checkpoint path")
