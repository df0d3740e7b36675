"""Live episodes: engines rebuilt from (level, stored actions), kept in an LRU, stepped one seq at a time.

The database is the truth. A cached engine is only a shortcut: before every step its
step count is checked against the episode row, and on any mismatch (an eviction, a
restart after kill -9, another worker process) it is rebuilt by replaying the
committed actions through the same engine. Nothing the client was told can be lost,
because a step's answer is sent only after its row is committed.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from datetime import UTC, datetime
from types import SimpleNamespace

import numpy as np
from sqlalchemy import bindparam, insert, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from vsearch_core.engine import Action, SearchEngine
from vsearch_core.envs.specs import EnvSpec, make_spec
from vsearch_core.metrics import shortest_search_length
from vsearch_core.replay import Replay

from . import models
from .db import Database
from .errors import Conflict, NotFound


def new_engine(spec: EnvSpec, level: int) -> SearchEngine:
    """A one-episode engine reset to `level` (one scene slot, so it stays small in the LRU)."""
    engine = SearchEngine(spec, 1, pool_capacity=1)
    engine.reset(levels=[level])
    return engine


def spec_of(episode: models.Episode | models.Replay) -> EnvSpec:
    """The episode's env; a study's step limit replaces the env's, so the engine itself truncates there."""
    spec = make_spec(episode.env, (episode.grid_h, episode.grid_w))
    max_steps = getattr(episode, "max_steps", None)
    return dataclasses.replace(spec, max_steps=max_steps) if max_steps else spec


def as_utc(dt: datetime) -> datetime:
    return dt if dt.tzinfo is not None else dt.replace(tzinfo=UTC)


def episode_actions(session: Session, episode_id: str, upto: int, after: int = 0) -> list[int]:
    """The committed actions with after < seq <= upto, in order."""
    rows = session.scalars(
        select(models.Step.action)
        .where(models.Step.episode_id == episode_id, models.Step.seq > after, models.Step.seq <= upto)
        .order_by(models.Step.seq)
    )
    return list(rows)


def rebuild(spec: EnvSpec, level: int, actions: list[int]) -> SearchEngine:
    """The engine state after replaying `actions` from the level's start."""
    engine = new_engine(spec, level)
    for a in actions:
        engine.step(np.array([a], dtype=np.int64))
    return engine


_SIZES: dict[tuple, int] = {}


def _walk_nbytes(obj, seen: set[int], depth: int = 0) -> int:
    if id(obj) in seen or depth > 5:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return int(obj.nbytes)
    if isinstance(obj, dict):
        return sum(_walk_nbytes(v, seen, depth + 1) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(_walk_nbytes(v, seen, depth + 1) for v in obj)
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(obj, torch.Tensor):
        return int(obj.untyped_storage().nbytes())
    if hasattr(obj, "__dict__"):
        return _walk_nbytes(vars(obj), seen, depth + 1)
    return sum(_walk_nbytes(getattr(obj, a, None), seen, depth + 1) for a in getattr(type(obj), "__slots__", ()))


def engine_nbytes(engine: SearchEngine) -> int:
    """Bytes an engine keeps (its arrays and tensors), measured once per env and grid.

    Resident memory per cached engine measured about 1.6-2x this figure (allocator
    slack and scene-generation temporaries), so the live budget counts it twice.
    """
    key = (engine.spec.name, tuple(engine.spec.grid))
    size = _SIZES.get(key)
    if size is None:
        size = _SIZES[key] = 2 * _walk_nbytes(engine, set()) + 64 * 1024
    return size


@dataclass
class LiveEntry:
    lock: threading.Lock = field(default_factory=threading.Lock)
    engine: SearchEngine | None = None
    owner: LiveEpisodes | None = None

    @property
    def nbytes(self) -> int:
        return 0 if self.engine is None else engine_nbytes(self.engine)

    def engine_at(self, session: Session, episode: models.Episode) -> SearchEngine:
        """An engine exactly at the episode's committed step.

        The cached one as it is, or caught up on the steps another worker process
        committed meanwhile, or (after an eviction or a restart) rebuilt from the start.
        """
        e = self.engine
        at = -1 if e is None or int(e.level[0]) != episode.level else int(e.steps[0])
        if at == episode.step:
            return e
        if 0 <= at < episode.step:
            missing = episode_actions(session, episode.id, episode.step, after=at)
            if len(missing) == episode.step - at:
                for a in missing:
                    e.step(np.array([a], dtype=np.int64))
                return e
        actions = episode_actions(session, episode.id, episode.step)
        if len(actions) != episode.step:
            raise RuntimeError(f"episode {episode.id} has {len(actions)} stored steps but claims {episode.step}")
        self.engine = e = rebuild(spec_of(episode), episode.level, actions)
        if self.owner is not None:
            self.owner.evict()
        return e


class LiveEpisodes:
    """An LRU of live engines keyed by episode id, bounded by count and by bytes.

    Entries whose lock is held are never evicted. Only ids of episodes that exist get
    an entry: callers look an unknown id up in the database (`get` first), so made-up
    ids cannot push real engines out.
    """

    def __init__(self, capacity: int, max_bytes: int | None = None):
        self.capacity = max(1, int(capacity))
        self.max_bytes = None if max_bytes is None else max(1, int(max_bytes))
        self._entries: OrderedDict[str, LiveEntry] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, episode_id: str) -> LiveEntry | None:
        """The cached entry, or None; never creates one."""
        with self._lock:
            return self._entries.get(episode_id)

    def entry(self, episode_id: str) -> LiveEntry:
        """The entry of an episode known to exist (created if missing, moved to the LRU's end)."""
        with self._lock:
            e = self._entries.get(episode_id)
            if e is None:
                e = self._entries[episode_id] = LiveEntry(owner=self)
            self._entries.move_to_end(episode_id)
            self._evict_locked(keep=episode_id)
            return e

    def evict(self) -> None:
        with self._lock:
            self._evict_locked()

    def _evict_locked(self, keep: str | None = None) -> None:
        over_count = len(self._entries) > self.capacity
        total = self.nbytes_locked() if self.max_bytes is not None else 0
        if not over_count and (self.max_bytes is None or total <= self.max_bytes):
            return
        for key in list(self._entries):
            if len(self._entries) <= self.capacity and (self.max_bytes is None or total <= self.max_bytes):
                break
            e = self._entries[key]
            if key != keep and not e.lock.locked():
                total -= e.nbytes
                del self._entries[key]

    def nbytes_locked(self) -> int:
        return sum(e.nbytes for e in self._entries.values())

    @property
    def nbytes(self) -> int:
        with self._lock:
            return self.nbytes_locked()

    def put(self, episode_id: str, engine: SearchEngine) -> None:
        e = self.entry(episode_id)
        e.engine = engine
        with self._lock:
            self._evict_locked(keep=episode_id)

    def __len__(self) -> int:
        return len(self._entries)


def start_episode(spec: EnvSpec, level: int, *, kind: str, agent: str | None = None,
                  participant_id: str | None = None, index: int | None = None,
                  max_steps: int | None = None) -> tuple[models.Episode, SearchEngine]:
    """A new episode row (not yet added to a session) and its engine at step 0.

    `max_steps` is a study's step limit, below the env's own."""
    if max_steps:
        spec = dataclasses.replace(spec, max_steps=min(int(max_steps), spec.max_steps))
    engine = new_engine(spec, level)
    start = engine.start[0]
    targets = engine.targets[0]
    episode = models.Episode(
        id=models.new_id(),
        env=spec.name,
        grid_h=spec.grid[0],
        grid_w=spec.grid[1],
        level=int(level),
        kind=kind,
        agent=agent,
        participant_id=participant_id,
        index=index,
        start_row=int(start[0]),
        start_col=int(start[1]),
        row=int(start[0]),
        col=int(start[1]),
        step=0,
        found=0,
        num_targets=int(targets.shape[0]),
        target_cells=[[int(r), int(c)] for r, c in targets],
        shortest=shortest_search_length(start, targets, spec.grid, spec.wrap_cols),
        terminated=False,
        truncated=False,
        max_steps=spec.max_steps if max_steps else None,
        created_at=models.utcnow(),
    )
    return episode, engine


def replay_of(session: Session, episode: models.Episode, player: str, who: str, pending: list[models.Step] = ()) -> models.Replay:
    """The replay row of a finished episode from its stored steps (plus steps not yet flushed)."""
    steps = list(session.scalars(select(models.Step).where(models.Step.episode_id == episode.id).order_by(models.Step.seq)))
    seen = {s.seq for s in steps}
    steps += [s for s in pending if s.seq not in seen]
    steps.sort(key=lambda s: s.seq)
    t0 = as_utc(episode.created_at)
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
    )
    return replay_row(replay, episode_id=episode.id)


def replay_row(replay: Replay, *, episode_id: str | None = None, evaluation_id: str | None = None,
               run: int | None = None, memory: bytes | None = None) -> models.Replay:
    data = replay.to_dict()
    data["has_memory"] = memory is not None
    m = data["metrics"]
    return models.Replay(
        id=models.new_id(),
        env=replay.env,
        grid_h=int(replay.grid[0]),
        grid_w=int(replay.grid[1]),
        level=int(replay.level),
        player=replay.player,
        agent=replay.agent,
        steps=int(m["steps"]),
        success=bool(m["success"]),
        spl=float(m["spl"]),
        data=data,
        memory=memory,
        has_memory=memory is not None,
        episode_id=episode_id,
        evaluation_id=evaluation_id,
        run=run,
        created_at=models.utcnow(),
    )


def replay_player(episode: models.Episode) -> tuple[str, str]:
    """(player, who) recorded in the replay of a finished episode."""
    if episode.kind in ("practice", "trial"):
        return "human", episode.participant_id or "participant"
    if episode.kind == "agent":
        return "agent", episode.agent or "agent"
    return "api", "api client"


_EPISODES = models.Episode.__table__
_STEPS = models.Step.__table__
# built once: the step path runs these on every key press, and building a statement costs more than running it
_SELECT_EPISODE = select(_EPISODES).where(_EPISODES.c.id == bindparam("episode_id"))
_INSERT_STEP = insert(_STEPS)
_UPDATE_EPISODE = (update(_EPISODES).where(_EPISODES.c.id == bindparam("episode_id"))
                   .values(step=bindparam("u_step"), row=bindparam("u_row"), col=bindparam("u_col"),
                           found=bindparam("u_found"), terminated=bindparam("u_terminated"),
                           truncated=bindparam("u_truncated")))
_FINISH_EPISODE = (update(_EPISODES).where(_EPISODES.c.id == bindparam("episode_id"))
                   .values(finished_at=bindparam("u_finished_at"), replay_id=bindparam("u_replay_id")))


class RowSnapshot(SimpleNamespace):
    """A row's values as plain attributes. The step path reads and writes rows through prebuilt
    statements; building ORM objects for them cost a third of a step (measured: 0.35 of 1.3 ms)."""


class EpisodeSnapshot(RowSnapshot):
    done = property(lambda self: self.terminated or self.truncated)
    grid = property(lambda self: (self.grid_h, self.grid_w))


def load_episode(session: Session, episode_id: str) -> EpisodeSnapshot | None:
    """A snapshot of the episode row (never flushed back)."""
    row = session.execute(_SELECT_EPISODE, {"episode_id": episode_id}).mappings().one_or_none()
    return None if row is None else EpisodeSnapshot(**row)


def apply_step(db: Database, session: Session, lives: LiveEpisodes, episode_id: str, seq: int,
               action: str, client_ts: float | None, *, kinds: tuple[str, ...]) -> tuple[models.Episode, models.Step]:
    """Step an episode by one action, idempotently by `seq`; the step row is committed on return.

    Only episodes of the given `kinds` are found (participants' episodes are not open to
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
        engine = entry.engine_at(session, episode)
        result = engine.step(np.array([code], dtype=np.int64))
        pos = result.position[0]
        values = dict(
            episode_id=episode.id, seq=seq, action=code, row=int(pos[0]), col=int(pos[1]),
            reward=float(result.reward[0]), found_now=int(result.found_now[0]), found=int(engine.found[0].sum()),
            terminated=bool(result.terminated[0]), truncated=bool(result.truncated[0]), server_ts=models.utcnow(),
            client_ts=client_ts,
        )
        step = RowSnapshot(**values)
        episode.step, episode.row, episode.col, episode.found = seq, step.row, step.col, step.found
        episode.terminated, episode.truncated = step.terminated, step.truncated
        replay = None
        if episode.done:
            episode.finished_at = step.server_ts
            replay = replay_of(session, episode, *replay_player(episode), pending=[step])
            episode.replay_id = replay.id
        try:
            with db.transaction(session):
                session.execute(_INSERT_STEP, [values])
                session.execute(_UPDATE_EPISODE, {
                    "episode_id": episode.id, "u_step": seq, "u_row": step.row, "u_col": step.col, "u_found": step.found,
                    "u_terminated": step.terminated, "u_truncated": step.truncated})
                if replay is not None:
                    session.execute(_FINISH_EPISODE, {"episode_id": episode.id, "u_finished_at": episode.finished_at,
                                                      "u_replay_id": replay.id})
                    session.add(replay)
        except IntegrityError:
            # another process committed this seq first: answer as a retry of it
            session.rollback()
            entry.engine = None
            episode = load_episode(session, episode_id)
            return episode, _stored_retry(session, episode, seq, code)
        except BaseException:
            session.rollback()
            entry.engine = None
            raise
        return episode, step


def truncate_episode(db: Database, session: Session, lives: LiveEpisodes, episode_id: str) -> models.Episode:
    """End an open episode as truncated where it stands (a study's time limit ran out) and record its replay."""
    entry = lives.entry(episode_id)
    with entry.lock:
        episode = load_episode(session, episode_id)
        if episode is None or episode.done:
            return episode
        episode.truncated = True
        episode.finished_at = models.utcnow()
        replay = replay_of(session, episode, *replay_player(episode))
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


def current_view(session: Session, lives: LiveEpisodes, episode: models.Episode) -> np.ndarray:
    """The 64×64 RGB view at the episode's committed position."""
    entry = lives.entry(episode.id)
    with entry.lock:
        engine = entry.engine_at(session, episode)
        image, _ = engine.observe()
    return image[0]


def view_at(session: Session, lives: LiveEpisodes, episode: models.Episode, row: int, col: int) -> np.ndarray:
    """The 64×64 RGB view of one cell of the episode's level (a cell the participant has entered)."""
    entry = lives.entry(episode.id)
    with entry.lock:
        engine = entry.engine_at(session, episode)
        return engine.pool.views[int(engine.slot[0]), row, col].copy()


def episode_path(session: Session, episode: models.Episode) -> list[list[int]]:
    """The positions the player stood on, from the start, in order (only cells they paid steps to see)."""
    rows = session.execute(select(models.Step.row, models.Step.col).where(models.Step.episode_id == episode.id)
                           .order_by(models.Step.seq))
    return [[episode.start_row, episode.start_col]] + [[r, c] for r, c in rows]


def visited_cells(session: Session, episode: models.Episode) -> list[list[int]]:
    rows = session.execute(select(models.Step.row, models.Step.col).where(models.Step.episode_id == episode.id))
    cells = {(episode.start_row, episode.start_col)} | {(r, c) for r, c in rows}
    return [list(c) for c in sorted(cells)]
