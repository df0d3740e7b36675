"""Recording: the rows that say what happened in an episode, built one way each.

- `step_values`: one step row, for a live step and for a stored agent episode alike;
- `replay_row`: the replay row of a `vsearch_core.replay.Replay`, the one episode record;
- `replay_of`: the replay of a finished live episode, from its stored steps;
- `agent_episode_rows`: the episode, step and replay rows of an agent episode that was
  played whole (the record already holds every step, so nothing is simulated twice).
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from server.core import models
from server.core.models import EpisodeKind
from server.services.episodes import new_episode_row  # the episodes service builds every episode row
from vsearch_core.envs.specs import EnvSpec
from vsearch_core.replay import Replay, memory_to_bytes


def as_utc(dt: datetime) -> datetime:
    return dt if dt.tzinfo is not None else dt.replace(tzinfo=UTC)


def step_values(episode_id: str, seq: int, action: int, position, *, reward: float, found_now: int, found: int,
                terminated: bool, truncated: bool, server_ts: datetime, client_ts: float | None = None) -> dict:
    """The column values of one step row."""
    return dict(
        episode_id=episode_id, seq=int(seq), action=int(action), row=int(position[0]), col=int(position[1]),
        reward=float(reward), found_now=int(found_now), found=int(found), terminated=bool(terminated),
        truncated=bool(truncated), server_ts=server_ts, client_ts=client_ts,
    )


def replay_steps(episode_id: str, replay: Replay, server_ts: datetime) -> list[dict]:
    """Step rows of a whole recorded episode (an agent's: it carries one reward per action)."""
    if replay.rewards is None or len(replay.rewards) != replay.steps:
        raise ValueError("a replay needs one reward per action to become step rows")
    found_at: dict[int, int] = {}
    for s in replay.found_steps:
        found_at[s] = found_at.get(s, 0) + 1
    rows, found, last = [], 0, replay.steps
    for seq, (action, position, reward) in enumerate(zip(replay.actions, replay.positions[1:], replay.rewards), start=1):
        found += found_at.get(seq, 0)
        rows.append(step_values(
            episode_id, seq, action, position, reward=reward, found_now=found_at.get(seq, 0), found=found,
            terminated=seq == last and replay.success, truncated=seq == last and not replay.success,
            server_ts=server_ts))
    return rows


def replay_row(replay: Replay, *, episode_id: str | None = None, evaluation_id: str | None = None,
               run: int | None = None, memory: bytes | None = None) -> models.Replay:
    data = replay.to_dict()
    data["has_memory"] = memory is not None
    return models.Replay(
        id=models.new_id(),
        env=replay.env,
        grid_h=int(replay.grid[0]),
        grid_w=int(replay.grid[1]),
        level=int(replay.level),
        player=replay.player,
        agent=replay.agent,
        steps=replay.steps,
        success=replay.success,
        spl=float(replay.spl),
        data=data,
        memory=memory,
        has_memory=memory is not None,
        episode_id=episode_id,
        evaluation_id=evaluation_id,
        run=run,
        created_at=models.utcnow(),
    )


def replay_player(episode) -> tuple[str, str]:
    """(player, who) recorded in the replay of a finished episode."""
    if episode.kind in (EpisodeKind.PRACTICE, EpisodeKind.TRIAL):
        return "human", episode.participant_id or "participant"
    if episode.kind == EpisodeKind.AGENT:
        return "agent", episode.agent or "agent"
    return "api", "api client"


def replay_of(session: Session, episode, pending: Iterable = ()) -> models.Replay:
    """The replay row of a finished episode from its stored steps (plus steps not yet flushed)."""
    steps = list(session.scalars(select(models.Step).where(models.Step.episode_id == episode.id).order_by(models.Step.seq)))
    seen = {s.seq for s in steps}
    steps += [s for s in pending if s.seq not in seen]
    steps.sort(key=lambda s: s.seq)
    t0 = as_utc(episode.created_at)
    player, who = replay_player(episode)
    replay = Replay(
        env=episode.env,
        grid=(episode.grid_h, episode.grid_w),
        level=episode.level,
        player=player,
        agent=who,
        actions=[s.action for s in steps],
        positions=[(episode.start_row, episode.start_col)] + [(s.row, s.col) for s in steps],
        found_steps=[s.seq for s in steps for _ in range(s.found_now)],
        target_cells=[tuple(c) for c in episode.target_cells],
        timestamps=[round((as_utc(s.server_ts) - t0).total_seconds(), 4) for s in steps],
        rewards=[float(s.reward) for s in steps],
    )
    return replay_row(replay, episode_id=episode.id)


def agent_episode_rows(spec: EnvSpec, replay: Replay, agent: str, *, evaluation_id: str | None = None,
                       run: int | None = None, with_episode: bool = True):
    """(episode, step rows, replay row) of an agent episode played whole; (None, [], replay) without the episode."""
    replay.agent = agent
    memory = memory_to_bytes(replay.memory) if replay.memory is not None else None
    if not with_episode:
        return None, [], replay_row(replay, evaluation_id=evaluation_id, run=run, memory=memory)
    episode = new_episode_row(spec, replay.level, replay.positions[0], replay.target_cells, kind=EpisodeKind.AGENT,
                              agent=agent)
    now = models.utcnow()
    steps = replay_steps(episode.id, replay, now)
    last = steps[-1]
    episode.step, episode.row, episode.col, episode.found = last["seq"], last["row"], last["col"], last["found"]
    episode.terminated, episode.truncated, episode.finished_at = last["terminated"], last["truncated"], now
    row = replay_row(replay, episode_id=episode.id, evaluation_id=evaluation_id, run=run, memory=memory)
    episode.replay_id = row.id
    return episode, steps, row
