"""Agents the server can run: baselines, shipped policies and uploaded checkpoints by id.

A filesystem path is never taken from a request. Only baseline names, the shipped
kinds and ids of uploaded checkpoints resolve; the checkpoint's path is built here.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from sqlalchemy.orm import Session

from vsearch_core.baselines import BASELINES
from vsearch_core.envs.specs import ENV_NAMES, EnvSpec, SpecError, make_spec
from vsearch_core.evaluation import EpisodeRecord, play_episodes
from vsearch_core.policies import TRAINED_KINDS, make_policy
from vsearch_core.replay import Replay, memory_to_bytes

from . import models
from .live import new_engine, replay_row, start_episode


def checkpoint_path(data_dir: Path, policy_id: str) -> Path:
    return data_dir / "policies" / f"{policy_id}.pt"


def resolve_agent(session: Session, data_dir: Path, name: str, spec: EnvSpec, *, seed: int = 0, deterministic: bool = False):
    """A playing Policy for a baseline name, a shipped kind, or an uploaded checkpoint id."""
    if name in BASELINES or name in TRAINED_KINDS:
        return make_policy(name, spec, seed=seed, deterministic=deterministic)
    uploaded = session.get(models.Policy, name)
    if uploaded is None:
        raise SpecError(
            f"unknown agent {name!r}; choose a baseline ({', '.join(BASELINES)}), {' or '.join(TRAINED_KINDS)}, "
            "or the id of an uploaded checkpoint (GET /api/policies)"
        )
    path = checkpoint_path(data_dir, uploaded.id)
    if not path.is_file():
        raise SpecError(f"the file of uploaded checkpoint {name!r} is missing from the server's data dir")
    try:
        return make_policy(str(path), spec, seed=seed, deterministic=deterministic)
    except Exception as err:  # a checkpoint that does not load is the uploader's mistake, not a server bug
        reason = str(err).replace(str(path), f"checkpoint {name}")  # the server's paths stay private
        raise SpecError(f"uploaded checkpoint {name!r} cannot be played on {spec.name}: {reason}") from None


@functools.lru_cache(maxsize=None)
def shipped_status(kind: str, env: str) -> tuple[bool, str | None]:
    """Whether the shipped `kind` policy loads for `env` (and why not)."""
    try:
        make_policy(kind, make_spec(env))
    except Exception as err:  # a missing or broken optional package means "not available", nothing more
        return False, str(err)
    return True, None


def shipped_envs(kind: str) -> list[str]:
    return [env for env in ENV_NAMES if shipped_status(kind, env)[0]]


def play_agent(spec: EnvSpec, policy, level: int, seed: int) -> EpisodeRecord:
    """One whole episode of `policy` on `level`, with the memory maps when the agent has them."""
    engine = new_engine(spec, level)
    (record,) = play_episodes(engine, policy, [level], seed, record_memory=True)
    return record


def record_to_rows(spec: EnvSpec, record: EpisodeRecord, agent: str, *, evaluation_id: str | None = None,
                   run: int | None = None, with_episode: bool = True):
    """(episode, steps, replay) rows of a finished agent episode; steps re-derived through the engine."""
    replay = Replay.from_record(record)
    replay.agent = agent
    memory = memory_to_bytes(record.memory) if record.memory is not None else None
    if not with_episode:
        return None, [], replay_row(replay, evaluation_id=evaluation_id, run=run, memory=memory)
    episode, engine = start_episode(spec, record.level, kind="agent", agent=agent)
    now = models.utcnow()
    steps = []
    for seq, a in enumerate(record.actions, start=1):
        result = engine.step(np.array([a], dtype=np.int64))
        pos = result.position[0]
        steps.append(models.Step(
            episode_id=episode.id, seq=seq, action=int(a), row=int(pos[0]), col=int(pos[1]),
            reward=float(result.reward[0]), found_now=int(result.found_now[0]), found=int(engine.found[0].sum()),
            terminated=bool(result.terminated[0]), truncated=bool(result.truncated[0]), server_ts=now, client_ts=None,
        ))
    last = steps[-1]
    episode.step, episode.row, episode.col, episode.found = last.seq, last.row, last.col, last.found
    episode.terminated, episode.truncated, episode.finished_at = last.terminated, last.truncated, now
    row = replay_row(replay, episode_id=episode.id, evaluation_id=evaluation_id, run=run, memory=memory)
    episode.replay_id = row.id
    return episode, steps, row

