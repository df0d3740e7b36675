"""The live-engine cache: engines rebuilt from (level, stored actions), kept in an LRU.

The database is the truth (`server.services.steps` commits each step). A cached engine is only a
shortcut: before every step its step count is checked against the episode row, and on any
mismatch (an eviction, a restart after kill -9, another worker process) it is rebuilt by
replaying the committed actions through the same engine.
"""

from __future__ import annotations

import asyncio
import ctypes
import ctypes.util
import dataclasses
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from server.core import models
from vsearch_core.engine import SearchEngine
from vsearch_core.envs.specs import EnvSpec, make_spec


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


def known_nbytes(spec: EnvSpec) -> int | None:
    """spec_nbytes where this process has measured it already, else None (nothing is built)."""
    return _SIZES.get((spec.name, tuple(spec.grid)))


def spec_nbytes(spec: EnvSpec) -> int:
    """What an engine of this env and grid counts in the live cache (one is built the first time)."""
    size = _SIZES.get((spec.name, tuple(spec.grid)))
    return size if size is not None else engine_nbytes(new_engine(spec, 0))


PARTICIPANT_KINDS = (models.EpisodeKind.PRACTICE, models.EpisodeKind.TRIAL)


@dataclass
class LiveEntry:
    lock: threading.Lock = field(default_factory=threading.Lock)
    engine: SearchEngine | None = None
    owner: LiveEpisodes | None = None
    # the async step path's step in flight (`server.services.steps.step_async`): the next request for the
    # episode waits for it, so one episode's steps are applied one at a time, in order
    inflight: asyncio.Future | None = None
    # (seq, action, episode, step) of the step this worker last committed through that path, so that
    # a client re-sending it (a lost answer) is answered without a trip to the database: a stored
    # step never changes
    last: tuple | None = None
    participant: bool = False  # a study participant's episode (else an anonymous API one)
    used: float = 0.0  # time.monotonic() of its last look-up

    @property
    def nbytes(self) -> int:
        return 0 if self.engine is None else engine_nbytes(self.engine)

    def engine_at(self, session: Session, episode: models.Episode) -> SearchEngine:
        """An engine exactly at the episode's committed step.

        The cached one as it is, or caught up on the steps another worker process
        committed meanwhile, or (after an eviction or a restart) rebuilt from the start.
        """
        self.participant = episode.kind in PARTICIPANT_KINDS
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
    """An LRU of live engines keyed by episode id, bounded by count and by bytes, participants first.

    Participants' engines have a reserved share (`participant_share`) of both bounds: anonymous API
    engines may fill only the rest, so a flood of them evicts its own, never a participant's. Over
    the bounds, anonymous engines go first (least recently used first), then participants' finished
    or idle ones; a participant's active engine (unfinished, used within `active_s`) is never
    evicted, nor is an entry whose lock is held. Only ids of episodes that exist get an entry:
    callers look an unknown id up in the database (`get` first), so made-up ids cannot push real
    engines out. Evictions that free memory ask the allocator to give it back to the system.
    """

    def __init__(self, capacity: int, max_bytes: int | None = None, participant_share: float = 0.0,
                 active_s: float = 600.0):
        self.capacity = max(1, int(capacity))
        self.max_bytes = None if max_bytes is None else max(1, int(max_bytes))
        share = min(1.0, max(0.0, float(participant_share)))
        self.anonymous_capacity = max(1, int(self.capacity * (1 - share)))
        self.anonymous_max_bytes = None if self.max_bytes is None else max(1, int(self.max_bytes * (1 - share)))
        self.active_s = float(active_s)
        self.evicted = 0
        self._entries: OrderedDict[str, LiveEntry] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, episode_id: str) -> LiveEntry | None:
        """The cached entry, or None; never creates one."""
        with self._lock:
            return self._entries.get(episode_id)

    def entry(self, episode_id: str, kind: str | None = None) -> LiveEntry:
        """The entry of an episode known to exist (created if missing, moved to the LRU's end); `kind`, the
        episode's, says whether it is a participant's."""
        with self._lock:
            e = self._entries.get(episode_id)
            if kind is not None and e is not None:
                e.participant = kind in PARTICIPANT_KINDS
            e_new = e is None
            if e_new:  # without a kind, a participant's until its episode says (engine_at): never evicted too soon
                e = self._entries[episode_id] = LiveEntry(owner=self, participant=kind is None or kind in PARTICIPANT_KINDS)
            e.used = time.monotonic()
            self._entries.move_to_end(episode_id)
            if e_new:
                # only a new entry can take the cache over its bounds (a rebuilt engine calls evict()):
                # summing every entry's bytes on each key press cost 0.3 ms with 150 players
                self._evict_locked(keep=episode_id)
            return e

    def evict(self) -> None:
        with self._lock:
            self._evict_locked()

    def _evictable(self, key: str, e: LiveEntry, keep: str | None, now: float) -> bool:
        if key == keep or e.lock.locked() or e.inflight is not None:
            return False
        if not e.participant:
            return True
        engine = e.engine
        return engine is None or bool(engine.done[0]) or now - e.used > self.active_s  # never an active one

    def _evict_locked(self, keep: str | None = None) -> None:
        anonymous = [(k, e) for k, e in self._entries.items() if not e.participant]
        count, anon_count = len(self._entries), len(anonymous)
        total = anon_bytes = 0
        if self.max_bytes is not None:
            anon_bytes = sum(e.nbytes for _, e in anonymous)
            total = anon_bytes + sum(e.nbytes for e in self._entries.values() if e.participant)

        def over_all() -> bool:
            return count > self.capacity or (self.max_bytes is not None and total > self.max_bytes)

        def over_anonymous() -> bool:
            return anon_count > self.anonymous_capacity or (
                self.anonymous_max_bytes is not None and anon_bytes > self.anonymous_max_bytes)

        if not over_all() and not over_anonymous():
            return
        now = time.monotonic()
        freed = 0
        for key, e in anonymous:  # anonymous engines first, least recently used first
            if not over_all() and not over_anonymous():
                break
            if self._evictable(key, e, keep, now):
                size = e.nbytes
                total, anon_bytes, count, anon_count = total - size, anon_bytes - size, count - 1, anon_count - 1
                freed += size
                del self._entries[key]
                self.evicted += 1
        if over_all():  # then participants' finished or idle engines
            for key, e in list(self._entries.items()):
                if not over_all():
                    break
                if e.participant and self._evictable(key, e, keep, now):
                    size = e.nbytes
                    total, count = total - size, count - 1
                    freed += size
                    del self._entries[key]
                    self.evicted += 1
        if freed:
            give_back_memory()

    def nbytes_locked(self) -> int:
        return sum(e.nbytes for e in self._entries.values())

    @property
    def nbytes(self) -> int:
        with self._lock:
            return self.nbytes_locked()

    def stats(self) -> dict:
        with self._lock:
            anonymous = [e for e in self._entries.values() if not e.participant]
            return {"engines": len(self._entries), "bytes": self.nbytes_locked(), "anonymous_engines": len(anonymous),
                    "anonymous_bytes": sum(e.nbytes for e in anonymous),
                    "participant_engines": sum(e.engine is not None for e in self._entries.values() if e.participant),
                    "evicted": self.evicted}

    def put(self, episode_id: str, engine: SearchEngine, kind: str | None = None) -> None:
        e = self.entry(episode_id, kind)
        e.engine = engine
        with self._lock:
            self._evict_locked(keep=episode_id)

    def cached_view(self, episode_id: str, level: int, row: int, col: int) -> np.ndarray | None:
        """The view of one cell of the episode's level from its cached engine, without the database; None
        when no engine of that level is cached or the entry is busy (then `view_at` draws it)."""
        e = self.get(episode_id)
        if e is None or not e.lock.acquire(blocking=False):
            return None
        try:
            engine = e.engine
            if engine is None or int(engine.level[0]) != level:
                return None
            return engine.pool.views[int(engine.slot[0]), row, col].copy()
        finally:
            e.lock.release()

    def __len__(self) -> int:
        return len(self._entries)


# ---- giving freed memory back --------------------------------------------------------------------
# glibc keeps freed memory in its heaps, and raises its mmap threshold after each large free, so that
# engines freed by evictions stayed resident: a worker's RSS reached twice the live-engine cap under a
# flood of anonymous episodes and never came down. A fixed threshold keeps big arrays in mmaps of their
# own (unmapped when freed), and malloc_trim hands back the rest, from a thread of its own, at most
# every TRIM_EVERY_S.
TRIM_EVERY_S = 1.0
_trim_wanted = threading.Event()
_libc = None


def tune_allocator() -> None:
    """Fix glibc's mmap threshold (no-op off glibc) and start the trimming thread; once per process."""
    global _libc
    if _libc is not None:
        return
    try:
        _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        _libc.malloc_trim  # noqa: B018  (glibc only)
    except (OSError, AttributeError):
        _libc = False
        return
    M_MMAP_THRESHOLD = -3
    _libc.mallopt(M_MMAP_THRESHOLD, 256 * 1024)
    threading.Thread(target=_trimmer, name="vsearch-malloc-trim", daemon=True).start()


def _trimmer() -> None:
    while True:
        _trim_wanted.wait()
        _trim_wanted.clear()
        _libc.malloc_trim(0)
        time.sleep(TRIM_EVERY_S)


def give_back_memory() -> None:
    """Ask the trimming thread to return freed memory to the system (no-op before tune_allocator)."""
    if _libc:
        _trim_wanted.set()


def current_view(session: Session, lives: LiveEpisodes, episode: models.Episode) -> np.ndarray:
    """The 64×64 RGB view at the episode's committed position."""
    entry = lives.entry(episode.id, episode.kind)
    with entry.lock:
        engine = entry.engine_at(session, episode)
        image, _ = engine.observe()
    return image[0]


def view_at(session: Session, lives: LiveEpisodes, episode: models.Episode, row: int, col: int) -> np.ndarray:
    """The 64×64 RGB view of one cell of the episode's level (a cell the participant has entered).

    Any engine on the level has its views, whatever step it is at, so the cached one serves
    as it is: catching it up (or rebuilding it, scene and all) would cost a step's answer
    tens of milliseconds for pixels it already holds."""
    entry = lives.entry(episode.id, episode.kind)
    with entry.lock:
        engine = entry.engine
        if engine is None or int(engine.level[0]) != episode.level:
            engine = entry.engine_at(session, episode)
        return engine.pool.views[int(engine.slot[0]), row, col].copy()


