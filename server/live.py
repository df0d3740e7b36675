"""The live-engine cache: engines rebuilt from (level, stored actions), kept in an LRU.

The database is the truth (`server.steps` commits each step). A cached engine is only a
shortcut: before every step its step count is checked against the episode row, and on any
mismatch (an eviction, a restart after kill -9, another worker process) it is rebuilt by
replaying the committed actions through the same engine.
"""

from __future__ import annotations

import asyncio
import dataclasses
import sys
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from vsearch_core.engine import SearchEngine
from vsearch_core.envs.specs import EnvSpec, make_spec

from . import models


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
    # the async step path's step in flight (`server.steps.step_async`): the next request for the
    # episode waits for it, so one episode's steps are applied one at a time, in order
    inflight: asyncio.Future | None = None
    # (seq, action, episode, step) of the step this worker last committed through that path, so that
    # a client re-sending it (a lost answer) is answered without a trip to the database: a stored
    # step never changes
    last: tuple | None = None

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
                # only a new entry can take the cache over its bounds (a rebuilt engine calls evict()):
                # summing every entry's bytes on each key press cost 0.3 ms with 150 players
                self._evict_locked(keep=episode_id)
            self._entries.move_to_end(episode_id)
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
            if key != keep and not e.lock.locked() and e.inflight is None:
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


def current_view(session: Session, lives: LiveEpisodes, episode: models.Episode) -> np.ndarray:
    """The 64×64 RGB view at the episode's committed position."""
    entry = lives.entry(episode.id)
    with entry.lock:
        engine = entry.engine_at(session, episode)
        image, _ = engine.observe()
    return image[0]


def view_at(session: Session, lives: LiveEpisodes, episode: models.Episode, row: int, col: int) -> np.ndarray:
    """The 64×64 RGB view of one cell of the episode's level (a cell the participant has entered).

    Any engine on the level has its views, whatever step it is at, so the cached one serves
    as it is: catching it up (or rebuilding it, scene and all) would cost a step's answer
    tens of milliseconds for pixels it already holds."""
    entry = lives.entry(episode.id)
    with entry.lock:
        engine = entry.engine
        if engine is None or int(engine.level[0]) != episode.level:
            engine = entry.engine_at(session, episode)
        return engine.pool.views[int(engine.slot[0]), row, col].copy()


