"""The step transaction: one action applied to a live episode, idempotently by seq.

The database is the truth (see `server.core.live` for the engine cache). A step's row and the
episode's new state are committed together before the answer is sent, so nothing the
client was told can be lost; a retried seq answers with the stored step.
"""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

import numpy as np
from sqlalchemy import bindparam, insert, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from server.core import models
from server.core.commits import StepCommits, advance_params, guarded_advance
from server.core.db import Database
from server.core.errors import Conflict, NotFound
from server.core.live import LiveEpisodes
from server.services.recording import replay_of, step_values
from vsearch_core.engine import Action
from vsearch_core.metrics import episode_success

_EPISODES = models.Episode.__table__
_STEPS = models.Step.__table__
# built once: the step path runs these on every key press, and building a statement costs more than running it
_SELECT_EPISODE = select(_EPISODES).where(_EPISODES.c.id == bindparam("episode_id"))
_INSERT_STEP = insert(_STEPS)
_FINISH_EPISODE = (update(_EPISODES).where(_EPISODES.c.id == bindparam("episode_id"))
                   .values(finished_at=bindparam("u_finished_at"), replay_id=bindparam("u_replay_id")))
_ALL_COLUMNS = tuple(_EPISODES.c)  # the step that ends an episode needs the whole row (its replay does)


class _Stale(Exception):
    """The episode row is not where the cached engine stood (another worker, a time limit): go the slow way."""


class RowSnapshot(SimpleNamespace):
    """A row's values as plain attributes. The step path reads and writes rows through prebuilt
    statements; building ORM objects for them cost a third of a step (measured: 0.35 of 1.3 ms)."""


class EpisodeSnapshot(RowSnapshot):
    done = property(lambda self: self.terminated or self.truncated)
    success = property(lambda self: episode_success(self.found, self.num_targets))
    grid = property(lambda self: (self.grid_h, self.grid_w))


def load_episode(session: Session, episode_id: str) -> EpisodeSnapshot | None:
    """A snapshot of the episode row (never flushed back)."""
    row = session.execute(_SELECT_EPISODE, {"episode_id": episode_id}).mappings().one_or_none()
    return None if row is None else EpisodeSnapshot(**row)


def apply_step(db: Database, session: Session, lives: LiveEpisodes, episode_id: str, seq: int,
               action: str, client_ts: float | None, *, kinds: tuple[str, ...]) -> tuple[models.Episode, models.Step]:
    """Step an episode by one action, idempotently by `seq`; the step row is committed on return.

    The careful path, in one thread: the row is read first and the engine caught up (or rebuilt)
    to it, so any cache, retry or race is answered right. The endpoints take `step_async`, which
    group-commits the usual key press and comes here for everything else. Only episodes of the
    given `kinds` are found (participants' episodes are not open to
    the episodes API). The returned episode is a snapshot after this step.
    """
    code = int(Action[action])
    if lives.get(episode_id) is None:  # not cached: make sure it exists before it takes a cache slot
        found = load_episode(session, episode_id)
        if found is None or found.kind not in kinds:
            raise NotFound("no such episode")
    entry = lives.entry(episode_id)
    with entry.lock:
        episode = load_episode(session, episode_id)
        if episode is None or episode.kind not in kinds:
            raise NotFound("no such episode")
        if seq == episode.step:
            return episode, _stored_retry(session, episode, seq, code)
        if episode.done:
            raise Conflict(f"the episode is over after {episode.step} steps; no more steps are accepted")
        if seq != episode.step + 1:
            raise Conflict(f"expected seq {episode.step + 1} (or {episode.step} to retry the last step), got {seq}")
        values, step = _engine_step(entry.engine_at(session, episode), episode.id, seq, code, client_ts)
        episode.step, episode.row, episode.col, episode.found = seq, step.row, step.col, step.found
        episode.terminated, episode.truncated = step.terminated, step.truncated
        replay = None
        if episode.done:
            episode.finished_at = step.server_ts
            replay = replay_of(session, episode, pending=[step])
            episode.replay_id = replay.id
        try:
            with db.transaction(session):
                moved = session.execute(guarded_advance(len(kinds), _ALL_COLUMNS),
                                        advance_params(episode.id, seq, step, kinds)).first()
                if moved is None:  # another process moved the row since it was read
                    raise _Stale
                session.execute(_INSERT_STEP, [values])
                if replay is not None:
                    session.execute(_FINISH_EPISODE, {"episode_id": episode.id, "u_finished_at": episode.finished_at,
                                                      "u_replay_id": replay.id})
                    session.add(replay)
        except (IntegrityError, _Stale):
            # another process committed this seq first (or ended the episode): answer as a retry of it
            session.rollback()
            entry.engine = None
            episode = load_episode(session, episode_id)
            return episode, _stored_retry(session, episode, seq, code)
        except BaseException:
            session.rollback()
            entry.engine = None
            raise
        return episode, step


async def step_async(db: Database, commits: StepCommits, lives: LiveEpisodes, episode_id: str, seq: int,
                     action: str, client_ts: float | None, *, kinds: tuple[str, ...]) -> tuple[EpisodeSnapshot, RowSnapshot]:
    """`apply_step` for the async endpoints: the usual key press is group-committed (`server.core.commits`).

    When the cached engine stands at seq - 1, it is stepped here and its step queued for the
    worker's next group commit; the answer comes once that commit is done. Anything else (no
    cached engine, a retried or out-of-order seq, a row another worker moved, the step that
    ends the episode) goes through `apply_step`, which reads the row and decides; a re-sent step
    this worker committed is answered from memory. One episode's requests are taken one at a
    time: a request waits for the step in flight before it looks.
    """
    code = int(Action[action])
    entry = lives.get(episode_id)
    while entry is not None and entry.inflight is not None:
        await asyncio.wait([entry.inflight])
    last = None if entry is None else entry.last
    if last is not None and last[0] == seq and last[1] == code:
        return last[2], last[3]
    engine = None if entry is None else entry.engine
    if engine is not None and not engine.done[0] and int(engine.steps[0]) == seq - 1 and entry.lock.acquire(blocking=False):
        done = entry.inflight = asyncio.get_running_loop().create_future()
        try:
            try:
                values, step = _engine_step(engine, episode_id, seq, code, client_ts)
            finally:
                entry.lock.release()
            advance = advance_params(episode_id, seq, step, kinds)
            if step.terminated or step.truncated:
                episode = await db.run(lambda session: _finish_or_none(db, session, advance, values, step, kinds))
            else:
                row = await commits.advance(kinds, advance, values)
                episode = None if row is None else EpisodeSnapshot(**row)
            if episode is not None:
                entry.last = (seq, code, episode, step)
                return episode, step
            entry.engine = None  # the row disagreed: the slow path rebuilds the engine from the database
        except BaseException:
            entry.engine = None
            raise
        finally:
            entry.inflight = None
            done.set_result(None)
    return await db.run(lambda session: apply_step(db, session, lives, episode_id, seq, action, client_ts, kinds=kinds))


def _finish_or_none(db: Database, session: Session, advance: dict, values: dict, step: RowSnapshot,
                    kinds: tuple[str, ...]) -> EpisodeSnapshot | None:
    try:
        return _advance_and_finish(db, session, advance, values, step, kinds)
    except (_Stale, IntegrityError):  # rolled back
        return None


def _engine_step(engine, episode_id: str, seq: int, code: int, client_ts: float | None) -> tuple[dict, RowSnapshot]:
    """Step the engine by `code`: the new step row's values, and the same as a snapshot."""
    result = engine.step(np.array([code], dtype=np.int64))
    values = step_values(
        episode_id, seq, code, result.position[0], reward=result.reward[0], found_now=result.found_now[0],
        found=engine.found[0].sum(), terminated=result.terminated[0], truncated=result.truncated[0],
        server_ts=models.utcnow(), client_ts=client_ts)
    return values, RowSnapshot(**values)


def _advance_and_finish(db: Database, session: Session, advance: dict, values: dict, step: RowSnapshot,
                        kinds: tuple[str, ...]) -> EpisodeSnapshot:
    """The step that ends the episode: the same statements, and its replay, in one session transaction."""
    with db.transaction(session):
        row = session.execute(guarded_advance(len(kinds), _ALL_COLUMNS), advance).mappings().one_or_none()
        if row is None:
            raise _Stale
        session.execute(_INSERT_STEP, values)
        episode = EpisodeSnapshot(**row)
        episode.finished_at = step.server_ts
        replay = replay_of(session, episode, pending=[step])
        episode.replay_id = replay.id
        session.execute(_FINISH_EPISODE, {"episode_id": episode.id, "u_finished_at": episode.finished_at,
                                          "u_replay_id": replay.id})
        session.add(replay)
    return episode


def truncate_episode(db: Database, session: Session, lives: LiveEpisodes, episode_id: str) -> models.Episode:
    """End an open episode as truncated where it stands (a study's time limit ran out) and record its replay."""
    entry = lives.entry(episode_id)
    with entry.lock:
        episode = load_episode(session, episode_id)
        if episode is None or episode.done:
            return episode
        episode.truncated = True
        episode.finished_at = models.utcnow()
        replay = replay_of(session, episode)
        episode.replay_id = replay.id
        with db.transaction(session):
            # only if no step ended it meanwhile (another worker process)
            ended = session.execute(
                update(_EPISODES).where(_EPISODES.c.id == episode_id, _EPISODES.c.terminated.is_(False),
                                        _EPISODES.c.truncated.is_(False))
                .values(truncated=True, finished_at=episode.finished_at, replay_id=replay.id)).rowcount == 1
            if ended:
                session.add(replay)
        entry.engine = None
        return load_episode(session, episode_id)


def _stored_retry(session: Session, episode: models.Episode, seq: int, code: int) -> models.Step:
    step = session.scalar(select(models.Step).where(models.Step.episode_id == episode.id, models.Step.seq == seq))
    if step is None:
        raise Conflict(f"expected seq {episode.step + 1}, got {seq}")
    if step.action != code:
        raise Conflict(
            f"seq {seq} was already used for {Action(step.action).name}; send seq {episode.step + 1} for a new step"
        )
    return step
