"""Agents the server can run: baselines, shipped policies and uploaded checkpoints by id.

A filesystem path is never taken from a request. Only baseline names, the shipped
kinds and ids of uploaded checkpoints resolve; the checkpoint's path is built here.
"""

from __future__ import annotations

import functools
import pickle
from pathlib import Path

from sqlalchemy.orm import Session

from server.core import models
from server.core.caches import LRU
from server.core.live import new_engine
from vsearch_core.baselines import BASELINES
from vsearch_core.envs.specs import ENV_NAMES, EnvSpec, SpecError, make_spec
from vsearch_core.evaluation import play_episodes
from vsearch_core.policies import TRAINED_KINDS, make_policy
from vsearch_core.replay import Replay


def checkpoint_path(data_dir: Path, policy_id: str) -> Path:
    return data_dir / "policies" / f"{policy_id}.pt"


POLICIES = LRU(8)  # this agent process's loaded policies; resized to `policy_cache` by the pool


def load_agent(name: str, spec: EnvSpec, checkpoint: str | None = None, *, seed: int = 0, deterministic: bool = False):
    """A playing Policy: a baseline (new each time, it is cheap), or a trained one from the cache.

    `checkpoint` is the server-side path of an uploaded checkpoint (built by the server,
    never taken from a request); None for baselines and shipped kinds.
    """
    if checkpoint is None and name in BASELINES:
        return make_policy(name, spec, seed=seed, deterministic=deterministic)
    source = checkpoint if checkpoint is not None else name
    if checkpoint is None and name not in TRAINED_KINDS:
        raise SpecError(f"unknown agent {name!r}")
    key = (source, spec.name, tuple(spec.grid), bool(deterministic))
    try:
        return POLICIES.get(key, lambda: make_policy(source, spec, seed=seed, deterministic=deterministic))
    except SpecError as err:
        if checkpoint is None:
            raise
        reason = str(err).replace(checkpoint, f"checkpoint {name}")  # the server's paths stay private
        raise SpecError(f"uploaded checkpoint {name!r} cannot be played on {spec.name}: {reason}") from None
    except LOAD_ERRORS as err:  # a checkpoint that does not load is the uploader's mistake; other errors are bugs
        if checkpoint is None:
            raise
        reason = str(err).replace(checkpoint, f"checkpoint {name}")
        raise SpecError(f"uploaded checkpoint {name!r} cannot be played on {spec.name}: {reason}") from None


# what loading a file as a checkpoint raises when the file is wrong (torch.load, the state dict, the arch)
LOAD_ERRORS = (OSError, EOFError, ValueError, KeyError, TypeError, RuntimeError, pickle.UnpicklingError)


def unknown_agent(name: str) -> SpecError:
    return SpecError(
        f"unknown agent {name!r}; choose a baseline ({', '.join(BASELINES)}), {' or '.join(TRAINED_KINDS)}, "
        "or the id of an uploaded checkpoint (GET /api/policies)"
    )


def check_agent(session: Session, data_dir: Path, name: str, spec: EnvSpec) -> str | None:
    """Whether `name` can play `spec`, without loading it; returns the uploaded checkpoint's path (or None).

    Raises SpecError (a 422) with the reason otherwise, so bad requests never reach the agent pool.
    """
    if name in BASELINES:
        make_policy(name, spec)  # baselines are cheap; this checks the env they work on
        return None
    if name in TRAINED_KINDS:
        ok, why = shipped_status(name, spec.name)
        if not ok:
            raise SpecError(f"the shipped {name} policy is not available for {spec.name}: {why}")
        default = tuple(make_spec(spec.name).grid)
        if tuple(spec.grid) != default:
            raise SpecError(f"the shipped {name} policy for {spec.name} was trained on {default[0]}x{default[1]}, "
                            f"not {spec.grid[0]}x{spec.grid[1]}")
        return None
    uploaded = session.get(models.Policy, name)
    if uploaded is None:
        raise unknown_agent(name)
    path = checkpoint_path(data_dir, uploaded.id)
    if not path.is_file():
        raise SpecError(f"the file of uploaded checkpoint {name!r} is missing from the server's data dir")
    if uploaded.env and (uploaded.env != spec.name or (uploaded.grid_h, uploaded.grid_w) != tuple(spec.grid)):
        raise SpecError(f"uploaded checkpoint {name!r} was trained on {uploaded.env} {uploaded.grid_h}x{uploaded.grid_w}, "
                        f"not {spec.name} {spec.grid[0]}x{spec.grid[1]}")
    return str(path)


def resolve_agent(session: Session, data_dir: Path, name: str, spec: EnvSpec, *, seed: int = 0, deterministic: bool = False):
    """A playing Policy for a baseline name, a shipped kind, or an uploaded checkpoint id."""
    checkpoint = check_agent(session, data_dir, name, spec)
    return load_agent(name, spec, checkpoint, seed=seed, deterministic=deterministic)


def row_values(row) -> dict:
    """A table row's column values as a plain dict (to send a row between processes)."""
    return {c.key: getattr(row, c.key) for c in row.__table__.columns}


@functools.cache
def shipped_status(kind: str, env: str) -> tuple[bool, str | None]:
    """Whether the shipped `kind` policy loads for `env` (and why not)."""
    try:
        make_policy(kind, make_spec(env))
    except (ImportError, *LOAD_ERRORS) as err:  # a missing package or policy file means "not available"
        return False, str(err)
    return True, None


def shipped_envs(kind: str) -> list[str]:
    return [env for env in ENV_NAMES if shipped_status(kind, env)[0]]


def play_agent(spec: EnvSpec, policy, level: int, seed: int) -> Replay:
    """One whole episode of `policy` on `level`, with the memory maps when the agent has them."""
    engine = new_engine(spec, level)
    (record,) = play_episodes(engine, policy, [level], seed, record_memory=True)
    return record
