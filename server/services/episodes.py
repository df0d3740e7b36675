"""The episodes service: every episode row is built here, and the API's view of episodes.

- `new_episode_row` / `start_episode`: a new episode of any kind (API, agent, practice, trial);
- `store_agent_episode`: an agent episode played whole, stored in one transaction;
- plays: an agent episode that outlived its request (202), polled by id until stored;
- `episode_path` / `visited_cells`: read-outs of the stored steps;
- the API's public shape, and which spec a request may play.
"""

from __future__ import annotations

import dataclasses

from sqlalchemy import insert, select, update
from sqlalchemy.orm import Session

from server.core import models
from server.core.errors import Invalid, NotFound
from server.core.live import new_engine
from server.core.models import EpisodeKind
from server.schemas import AgentPlay, EpisodeMetrics, EpisodePublic
from vsearch_core.engine import SearchEngine
from vsearch_core.envs.specs import EnvSpec, make_spec
from vsearch_core.metrics import shortest_search_length, spl_term


def new_episode_row(spec: EnvSpec, level: int, start, targets, *, kind: str, agent: str | None = None,
                    participant_id: str | None = None, index: int | None = None,
                    max_steps: int | None = None) -> models.Episode:
    """A new episode row at step 0 (not yet added to a session)."""
    targets = [[int(r), int(c)] for r, c in targets]
    return models.Episode(
        id=models.new_id(), env=spec.name, grid_h=spec.grid[0], grid_w=spec.grid[1], level=int(level), kind=kind,
        agent=agent, participant_id=participant_id, index=index,
        start_row=int(start[0]), start_col=int(start[1]), row=int(start[0]), col=int(start[1]), step=0, found=0,
        num_targets=len(targets), target_cells=targets,
        shortest=shortest_search_length(start, targets, spec.grid, spec.wrap_cols),
        terminated=False, truncated=False, max_steps=max_steps, created_at=models.utcnow(),
    )


def start_episode(spec: EnvSpec, level: int, *, kind: str, agent: str | None = None,
                  participant_id: str | None = None, index: int | None = None,
                  max_steps: int | None = None) -> tuple[models.Episode, SearchEngine]:
    """A new episode row (not yet added to a session) and its engine at step 0.

    `max_steps` is a study's step limit, below the env's own."""
    if max_steps:
        spec = dataclasses.replace(spec, max_steps=min(int(max_steps), spec.max_steps))
    engine = new_engine(spec, level)
    episode = new_episode_row(spec, level, engine.start[0], engine.targets[0], kind=kind, agent=agent,
                              participant_id=participant_id, index=index,
                              max_steps=spec.max_steps if max_steps else None)
    return episode, engine


def add_agent_episode(session: Session, rows: dict) -> models.Episode:
    """Add an agent episode's rows ({"episode", "steps", "replay"}: column values) to the open transaction."""
    episode = models.Episode(**rows["episode"])
    session.add(episode)
    session.flush()
    session.execute(insert(models.Step.__table__), [{k: v for k, v in s.items() if k != "id"} for s in rows["steps"]])
    session.add(models.Replay(**rows["replay"]))
    return episode


def store_agent_episode(rows: dict, db, session: Session) -> EpisodePublic:
    with db.transaction(session):
        episode = add_agent_episode(session, rows)
    return episode_public(episode)


# ---- plays: agent episodes that outlive their request --------------------------------------

PLAYING, DONE, FAILED = "playing", "done", "failed"


def begin_play(db, session: Session, spec: EnvSpec, agent: str, level: int) -> models.Play:
    play = models.Play(id=models.new_id(), status=PLAYING, env=spec.name, agent=agent, level=int(level),
                       created_at=models.utcnow())
    with db.transaction(session):
        session.add(play)
    return play


def complete_play(db, play_id: str, rows: dict) -> None:
    """Store the finished episode and mark its play done, in one transaction (a session of its own:
    the request that started the play has been answered)."""
    with db.session() as session, db.transaction(session):
        episode = add_agent_episode(session, rows)
        session.execute(update(models.Play).where(models.Play.id == play_id)
                        .values(status=DONE, episode_id=episode.id, finished_at=models.utcnow()))


def fail_play(db, play_id: str, error: str) -> None:
    with db.session() as session, db.transaction(session):
        session.execute(update(models.Play).where(models.Play.id == play_id)
                        .values(status=FAILED, error=error[:2000], finished_at=models.utcnow()))


def recover_plays(db) -> int:
    """Plays a previous process left playing cannot finish (their agent processes are gone)."""
    with db.session() as session, db.transaction(session):
        return session.execute(update(models.Play).where(models.Play.status == PLAYING).values(
            status=FAILED, error="the server stopped while the agent played; ask for the episode again",
            finished_at=models.utcnow())).rowcount


def play_public(session: Session, play: models.Play) -> AgentPlay:
    episode = session.get(models.Episode, play.episode_id) if play.episode_id else None
    return AgentPlay(id=play.id, status=play.status, env=play.env, agent=play.agent, level=play.level,
                     url=f"/api/episodes/plays/{play.id}", episode=episode_public(episode) if episode else None,
                     error=play.error)


def get_play(session: Session, play_id: str) -> AgentPlay:
    play = session.get(models.Play, play_id)
    if play is None:
        raise NotFound("no such play")
    return play_public(session, play)


def episode_path(session: Session, episode) -> list[list[int]]:
    """The positions the player stood on, from the start, in order (only cells they paid steps to see)."""
    rows = session.execute(select(models.Step.row, models.Step.col).where(models.Step.episode_id == episode.id)
                           .order_by(models.Step.seq))
    return [[episode.start_row, episode.start_col]] + [[r, c] for r, c in rows]


def visited_cells(session: Session, episode) -> list[list[int]]:
    rows = session.execute(select(models.Step.row, models.Step.col).where(models.Step.episode_id == episode.id))
    cells = {(episode.start_row, episode.start_col)} | {(r, c) for r, c in rows}
    return [list(c) for c in sorted(cells)]


# ---- the episodes API ------------------------------------------------------------------

def grid_arg(grid) -> tuple[int, int] | int | None:
    return tuple(grid) if isinstance(grid, list) else grid


def episode_public(e) -> EpisodePublic:
    done = e.done
    metrics = None
    if done:
        metrics = EpisodeMetrics(steps=e.step, success=e.success, shortest=e.shortest,
                                 spl=spl_term(e.success, e.step, e.shortest), found=e.found)
    return EpisodePublic(
        id=e.id, env=e.env, grid=[e.grid_h, e.grid_w], level=e.level, agent=e.agent, position=[e.row, e.col],
        step=e.step, found=e.found, targets=e.num_targets, done=done, terminated=e.terminated, truncated=e.truncated,
        target_cells=e.target_cells if done else None, replay_id=e.replay_id, metrics=metrics,
    )


API_KINDS = (EpisodeKind.API, EpisodeKind.AGENT)  # participants' episodes are reachable only through /api/session


def api_episode(session: Session, episode_id: str) -> models.Episode:
    e = session.get(models.Episode, episode_id)
    if e is None or e.kind not in API_KINDS:
        raise NotFound("no such episode")
    return e


def play_spec(body, *, is_admin: bool, settings) -> EnvSpec:
    """The env spec a request asks for; grids with a side over `public_grid_max` need the admin token."""
    spec = make_spec(body.env, grid_arg(body.grid))
    if max(spec.grid) > settings.public_grid_max and not is_admin:
        raise Invalid(f"grid {spec.grid[0]}x{spec.grid[1]} is larger than {settings.public_grid_max} on a "
                      "side; larger grids need the admin token")
    return spec
