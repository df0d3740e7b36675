"""The environments and their specs."""

from __future__ import annotations

from fastapi import APIRouter

from server.schemas import EnvPublic
from vsearch_core.envs.specs import ENV_NAMES, make_spec
from vsearch_core.policies import agent_names

router = APIRouter(prefix="/envs", tags=["envs"])


@router.get("", response_model=list[EnvPublic])
def list_envs() -> list[EnvPublic]:
    out = []
    for name in ENV_NAMES:
        spec = make_spec(name)
        out.append(EnvPublic(name=spec.name, grid=list(spec.grid), wrap_cols=spec.wrap_cols, max_steps=spec.max_steps,
                             num_targets=spec.num_targets, gym_id=spec.gym_id, agents=agent_names(spec)))
    return out
