"""Group commit of the key-press path: the steps that arrive together are written in one transaction.

A step's answer waits for its commit (nothing a client was told can be lost), and a commit is
the step's dearest part: on PostgreSQL with its default durability, a commit waits for the
WAL to reach the disk (about 4 ms here, against 0.15 ms for a statement), and on SQLite
every commit takes the writer lock and writes a WAL frame. So the steps a worker receives in
the same turn of its event loop are queued, and one flush writes them all: for each, the
guarded UPDATE of its episode row (`WHERE step = seq - 1`, nothing written if another worker
or a time limit moved the row) and the INSERT of its step row, then one COMMIT for the lot.

- **SQLite**: the flush runs on the event loop right after the turn that queued it, on one raw
  DBAPI connection of this worker, under the database's writer lock (`Database.writing`). The
  statements are compiled once; SQLAlchemy's per-execute work cost more than SQLite's.
- **PostgreSQL**: the flush runs on an asyncio psycopg connection of this worker, pipelined (one
  round trip for the batch) in one transaction. The event loop goes on serving requests while
  the server syncs its WAL, and the steps that arrive meanwhile make up the next batch.

A flush that fails as a whole (a constraint, a lost connection) answers every step in it as
stale, and each then takes the slow path (`server.services.steps.apply_step`), which rebuilds its
engine from the database and commits on its own; so a failure costs time, never a step.
"""

from __future__ import annotations

import asyncio
import functools
import logging
from collections.abc import Sequence
from typing import Any

from sqlalchemy import bindparam, insert, or_, update

from server.core import models
from server.core.db import Database

log = logging.getLogger("vsearch.server")

_EPISODES = models.Episode.__table__
_STEPS = models.Step.__table__
MAX_BATCH = 256  # steps per transaction; a turn of the loop rarely brings more
# the row a queued step answers with: everything the step's answer and the view need, without
# the JSON and timestamp columns whose parsing cost more than the rest (the step that ends an
# episode, which needs them, goes through `server.services.steps` in a full transaction of its own)
RETURNED = [c for c in _EPISODES.c if c.name not in {"target_cells", "created_at", "finished_at"}]
_STEP_COLUMNS = [c for c in _STEPS.c if c.name != "id"]


@functools.cache
def guarded_advance(n_kinds: int, returning: tuple = tuple(RETURNED)):
    """The one guarded UPDATE that moves an episode row on by a step; every step path uses it.

    It writes only if the row is still where the caller's engine stood (`step = expect`, not over)
    and is of one of the caller's kinds (`kind_0` .. `kind_{n-1}`), and returns the row after it, so
    "nothing written" reads as no row. `_pg_batch_sql` is the same guard written for a whole batch."""
    return (update(_EPISODES)
            .where(_EPISODES.c.id == bindparam("episode_id"), _EPISODES.c.step == bindparam("expect"),
                   _EPISODES.c.terminated.is_(False), _EPISODES.c.truncated.is_(False),
                   or_(*(_EPISODES.c.kind == bindparam(f"kind_{i}") for i in range(n_kinds))))
            .values(step=bindparam("u_step"), row=bindparam("u_row"), col=bindparam("u_col"),
                    found=bindparam("u_found"), terminated=bindparam("u_terminated"),
                    truncated=bindparam("u_truncated"))
            .returning(*returning))


def advance_params(episode_id: str, seq: int, step, kinds: tuple[str, ...]) -> dict:
    """`guarded_advance`'s values for the step `seq` (a row snapshot with row, col, found, terminated, truncated)."""
    return {"episode_id": episode_id, "expect": seq - 1, "u_step": seq, "u_row": step.row, "u_col": step.col,
            "u_found": step.found, "u_terminated": step.terminated, "u_truncated": step.truncated,
            **{f"kind_{i}": k for i, k in enumerate(kinds)}}


_UPDATE_KEYS = ("expect", "u_step", "u_row", "u_col", "u_found", "u_terminated", "u_truncated")
_UPDATED = {"step": "u_step", "row": "u_row", "col": "u_col", "found": "u_found", "terminated": "u_terminated",
            "truncated": "u_truncated"}


@functools.cache
def _pg_batch_sql(dialect) -> str:
    """PostgreSQL: a whole batch as one statement, whatever its size (so it is prepared once).

    The steps travel as one array per column; `unnest` makes them rows, one UPDATE ... FROM
    advances every episode row still where its engine stood, and the INSERT stores the steps of
    exactly those. Sent in autocommit, the statement is its own transaction: one round trip
    and one WAL sync for the batch."""
    q = dialect.identifier_preparer.quote
    episodes, steps = q(_EPISODES.name), q(_STEPS.name)
    types = {c.name: c.type.compile(dialect=dialect) for c in _EPISODES.c}
    inputs = [("i", "INTEGER"), ("episode_id", types["id"]), ("kinds", "TEXT")]
    inputs += [(k, types[col] if col != "expect" else "INTEGER")
               for k, col in zip(_UPDATE_KEYS, ["expect", *_UPDATED])]
    inputs += [(f"s_{c.name}", c.type.compile(dialect=dialect)) for c in _STEP_COLUMNS]
    # %(...)b: arrays go in binary, which psycopg dumps without escaping each element as text
    unnest = ", ".join(f"%({name})b::{type_}[]" for name, type_ in inputs)
    names = ", ".join(q(name) for name, _ in inputs)
    sets = ", ".join(f"{q(col)} = v.{q(key)}" for col, key in _UPDATED.items())
    returned = ", ".join(f"e.{q(c.name)}" for c in RETURNED)
    stored = ", ".join(q(c.name) for c in _STEP_COLUMNS)
    stored_from = ", ".join(f"v.{q('s_' + c.name)}" for c in _STEP_COLUMNS)
    return (f"WITH v ({names}) AS (SELECT * FROM unnest({unnest})), "
            f"advanced AS (UPDATE {episodes} AS e SET {sets} FROM v "
            f"WHERE e.id = v.episode_id AND e.step = v.expect AND NOT e.terminated AND NOT e.truncated "
            f"AND e.kind = ANY(string_to_array(v.kinds, ',')) RETURNING v.i, {returned}), "
            f"stored AS (INSERT INTO {steps} ({stored}) SELECT {stored_from} FROM v JOIN advanced AS a ON a.i = v.i) "
            f"SELECT * FROM advanced")


class Compiled:
    """A Core statement compiled once for one dialect, run on a raw DBAPI cursor.

    Bind values go through each parameter's type as the dialect implements it (`bind_processor`),
    so what is stored is exactly what SQLAlchemy would store (SQLite's DATETIME text, say, which
    the generic type alone leaves to sqlite3's own adapter); returned columns go through their
    `result_processor`."""

    def __init__(self, statement, dialect, returned: Sequence = ()):
        compiled = statement.compile(dialect=dialect)
        self.sql = compiled.string
        self.positional = compiled.positiontup  # None for a named paramstyle
        self.binds = {name: b.type.dialect_impl(dialect).bind_processor(dialect) for name, b in compiled.binds.items()}
        self.names = [c.name for c in returned]
        self.results = [c.type.dialect_impl(dialect).result_processor(dialect, None) for c in returned]

    def params(self, values: dict) -> Any:
        out = {}
        for name, process in self.binds.items():
            v = values[name]
            out[name] = v if process is None or v is None else process(v)
        return out if self.positional is None else tuple(out[n] for n in self.positional)

    def row(self, raw: Sequence | None) -> dict | None:
        if raw is None:
            return None
        return {n: (v if p is None or v is None else p(v)) for n, p, v in zip(self.names, self.results, raw)}


class StepCommits:
    """One worker's queue of steps to commit; `advance()` answers once its step is committed.

    Only the event loop's thread uses it (the step endpoints are `async def`).
    """

    def __init__(self, db: Database):
        self.db = db
        self.dialect = db.engine.dialect
        self._pending: list[tuple[tuple[str, ...], dict, asyncio.Future]] = []
        self._flushing = False
        self._raw = None  # SQLite: this worker's DBAPI connection
        self._pg = None  # PostgreSQL: this worker's psycopg.AsyncConnection
        self._task: asyncio.Task | None = None  # PostgreSQL: the flush in progress
        self._compiled: dict[tuple[str, ...], tuple[Compiled, Compiled]] = {}
        self._returned_names = [c.name for c in RETURNED]
        self.batches = 0  # flushes and steps committed, for tests and benchmarks
        self.committed = 0

    def _sqlite_statements(self, kinds: tuple[str, ...]) -> tuple[Compiled, Compiled]:
        statements = self._compiled.get(kinds)
        if statements is None:
            step_binds = {c.name: bindparam(c.name) for c in _STEP_COLUMNS}
            statements = self._compiled[kinds] = (Compiled(guarded_advance(len(kinds)), self.dialect, RETURNED),
                                                  Compiled(insert(_STEPS).values(step_binds), self.dialect))
        return statements

    async def advance(self, kinds: tuple[str, ...], advance: dict, values: dict) -> dict | None:
        """Commit one step (`advance`: `advance_params`' values for the guarded UPDATE; `values`: the step row).

        The episode row after it, or None when the row was not where the caller's engine stood
        (or the flush failed): nothing of this step was written then."""
        params = advance
        future = asyncio.get_running_loop().create_future()
        self._pending.append((kinds, params | values, future))
        if not self._flushing:
            self._flushing = True
            asyncio.get_running_loop().call_soon(self._start_flush)
        return await future

    def _start_flush(self) -> None:
        if self.db.is_sqlite:
            try:
                while self._pending:  # nothing else runs meanwhile: one batch is all that queued
                    self._flush_sqlite(self._take())
            finally:
                self._flushing = False
        else:  # the loop keeps only a weak reference to a task: hold it until it is done
            self._task = asyncio.get_running_loop().create_task(self._flush_pg_loop())

    def _take(self) -> list:
        batch, self._pending = self._pending[:MAX_BATCH], self._pending[MAX_BATCH:]
        return batch

    @staticmethod
    def _answer(batch: list, rows: Sequence[dict | None]) -> None:
        for (_, _, future), row in zip(batch, rows):
            if not future.done():
                future.set_result(row)

    def _flush_sqlite(self, batch: list) -> None:
        rows: list[dict | None] = []
        try:
            raw = self._raw_connection()
            with self.db.writing():
                cursor = raw.cursor()
                try:
                    for kinds, params, _ in batch:
                        advance, store = self._sqlite_statements(kinds)
                        cursor.execute(advance.sql, advance.params(params))
                        row = advance.row(cursor.fetchone())
                        if row is not None:
                            cursor.execute(store.sql, store.params(params))
                        rows.append(row)
                    raw.commit()
                except BaseException:
                    raw.rollback()
                    raise
                finally:
                    cursor.close()
        except Exception as err:
            log.warning("a group commit of %d steps failed (each is retried on its own): %s", len(batch), err)
            self._drop_raw()
            rows = [None] * len(batch)
        else:
            self._count(batch, rows)
        self._answer(batch, rows)

    def _raw_connection(self):
        if self._raw is None:
            self._raw = self.db.engine.raw_connection()
        return self._raw

    def _drop_raw(self) -> None:
        raw, self._raw = self._raw, None
        if raw is not None:
            try:
                raw.invalidate()
            except Exception:  # already gone
                pass

    def _count(self, batch: list, rows: Sequence) -> None:
        self.batches += 1
        self.committed += sum(r is not None for r in rows)

    async def _flush_pg_loop(self) -> None:
        try:
            while self._pending:
                await self._flush_pg(self._take())
        finally:
            self._flushing = False

    async def _flush_pg(self, batch: list) -> None:
        columns: dict[str, list] = {"i": [], "episode_id": [], "kinds": []}
        for i, (kinds, params, _) in enumerate(batch):
            columns["i"].append(i)
            columns["episode_id"].append(params["episode_id"])
            columns["kinds"].append(",".join(kinds))
            for key in _UPDATE_KEYS:
                columns.setdefault(key, []).append(params[key])
            for c in _STEP_COLUMNS:
                columns.setdefault(f"s_{c.name}", []).append(params[c.name])
        rows: list[dict | None] = [None] * len(batch)
        try:
            conn = await self._pg_connection()
            cursor = await conn.execute(_pg_batch_sql(self.dialect), columns, prepare=True)
            for raw in await cursor.fetchall():
                rows[raw[0]] = dict(zip(self._returned_names, raw[1:]))
        except Exception as err:  # one statement in autocommit: all of the batch is stored, or none
            log.warning("a group commit of %d steps failed (each is retried on its own): %s", len(batch), err)
            await self._drop_pg()
            rows = [None] * len(batch)
        else:
            self._count(batch, rows)
        self._answer(batch, rows)

    async def _pg_connection(self):
        if self._pg is None or self._pg.closed:
            import psycopg

            args, kwargs = self.dialect.create_connect_args(self.db.engine.url)
            self._pg = await psycopg.AsyncConnection.connect(*args, **kwargs, autocommit=True)
        return self._pg

    async def _drop_pg(self) -> None:
        conn, self._pg = self._pg, None
        if conn is not None:
            try:
                await conn.close()
            except Exception:  # already broken
                pass

    async def close(self) -> None:
        """Close this worker's connections (the app's shutdown); queued steps are answered stale."""
        self._answer(self._pending, [None] * len(self._pending))
        self._pending = []
        await self._drop_pg()
        raw, self._raw = self._raw, None
        if raw is not None:
            raw.close()

