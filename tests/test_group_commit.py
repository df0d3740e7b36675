"""The async step path's group commit (server.core.commits): steps that arrive together share one
transaction, store exactly what the one-by-one path stores, and fall back safely when stale."""

import asyncio
import concurrent.futures

import pytest
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)
from sqlalchemy import select, update

from server.core import models
from server.core.commits import StepCommits
from server.core.db import Database
from server.core.errors import Conflict
from server.core.live import LiveEpisodes
from server.core.migrate import upgrade
from server.services.episodes import start_episode
from server.services.steps import apply_step, step_async
from vsearch_core.envs.specs import make_spec

LEVEL = 1_000_000_000
API = ("api",)


@pytest.fixture(params=["sqlite", "postgres"])
def db(request, tmp_path):
    url = (f"sqlite:///{tmp_path / 'commits.db'}" if request.param == "sqlite"
           else new_database(request.getfixturevalue("postgres")))
    database = Database(url)
    upgrade(database.engine, url)
    yield database
    database.dispose()


def _run(coroutine):
    """asyncio.run in a thread of its own: the browser tests' Playwright keeps an event loop
    running in the main thread for the whole session."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coroutine).result()


def _episodes(db, lives, n):
    ids = []
    for i in range(n):
        ep, engine = start_episode(make_spec("gaussian"), LEVEL + i, kind="api")
        with db.session() as s, db.transaction(s):
            s.add(ep)
        lives.put(ep.id, engine)
        ids.append(ep.id)
    return ids


def _stored(db, eid):
    with db.session() as s:
        return [tuple(getattr(r, c.name) for c in models.Step.__table__.c if c.name != "id")
                for r in s.scalars(select(models.Step).where(models.Step.episode_id == eid).order_by(models.Step.seq))]


def test_steps_that_arrive_together_are_one_commit_and_store_what_the_plain_path_stores(db):
    lives, commits = LiveEpisodes(64), StepCommits(db)
    grouped = _episodes(db, lives, 8)
    moves = ["DOWN", "RIGHT", "UP", "LEFT", "DOWN"]

    async def play():
        for seq, move in enumerate(moves, 1):
            answers = await asyncio.gather(*(step_async(db, commits, lives, e, seq, move, 0.5, kinds=API) for e in grouped))
            assert [s.seq for _, s in answers] == [seq] * len(grouped)
        await commits.close()

    _run(play())
    assert commits.batches == len(moves) and commits.committed == len(moves) * len(grouped)
    with db.session() as s:  # the same level and moves through the sync path, one commit per step
        other = LiveEpisodes(64)
        ep, engine = start_episode(make_spec("gaussian"), LEVEL, kind="api")
        with db.transaction(s):
            s.add(ep)
        other.put(ep.id, engine)
        for seq, move in enumerate(moves, 1):
            apply_step(db, s, other, ep.id, seq, move, 0.5, kinds=API)
    by_commit, one_by_one = _stored(db, grouped[0]), _stored(db, ep.id)
    assert len(by_commit) == len(moves)
    drop_ids_and_times = [(r[1:10], r[11], type(r[10]), r[10].tzinfo) for r in by_commit]
    assert drop_ids_and_times == [(r[1:10], r[11], type(r[10]), r[10].tzinfo) for r in one_by_one]
    with db.session() as s:
        row = s.get(models.Episode, grouped[0])
        assert row.step == len(moves) and (row.row, row.col) == by_commit[-1][3:5]


def test_a_row_another_worker_moved_falls_back_and_nothing_is_stored_twice(db):
    lives, commits = LiveEpisodes(64), StepCommits(db)
    (eid,) = _episodes(db, lives, 1)

    async def play():
        await step_async(db, commits, lives, eid, 1, "DOWN", None, kinds=API)
        # another worker stores seq 2 behind this worker's back: this worker's engine is now stale
        other = LiveEpisodes(8)
        with db.session() as s:
            apply_step(db, s, other, eid, 2, "RIGHT", None, kinds=API)
        _, again = await step_async(db, commits, lives, eid, 2, "RIGHT", None, kinds=API)  # its retry
        with pytest.raises(Conflict):  # the same seq with another action is refused
            await step_async(db, commits, lives, eid, 2, "UP", None, kinds=API)
        _, third = await step_async(db, commits, lives, eid, 3, "DOWN", None, kinds=API)
        await commits.close()
        return again, third

    again, third = _run(play())
    stored = _stored(db, eid)
    assert [r[1] for r in stored] == [1, 2, 3] and again.seq == 2 and third.seq == 3
    assert stored[1][2] == 3  # RIGHT (Action 3) is what seq 2 holds


def test_requests_for_one_episode_are_taken_in_order_and_a_resent_step_is_answered_from_memory(db):
    lives, commits = LiveEpisodes(64), StepCommits(db)
    (eid,) = _episodes(db, lives, 1)

    async def play():
        # seq 1, its re-send and seq 2 at once: the re-send waits for seq 1's commit, seq 2 for both
        answers = await asyncio.gather(step_async(db, commits, lives, eid, 1, "DOWN", None, kinds=API),
                                       step_async(db, commits, lives, eid, 1, "DOWN", None, kinds=API),
                                       step_async(db, commits, lives, eid, 2, "RIGHT", None, kinds=API))
        await commits.close()
        return answers

    (_, a), (_, b), (_, c) = _run(play())
    assert (a.seq, a.row, a.col) == (b.seq, b.row, b.col) and c.seq == 2
    assert [r[1] for r in _stored(db, eid)] == [1, 2] and commits.committed == 2


def test_a_step_on_an_ended_episode_is_not_committed(db):
    lives, commits = LiveEpisodes(64), StepCommits(db)
    (eid,) = _episodes(db, lives, 1)
    with db.session() as s, db.transaction(s):  # a study's time limit ended it behind the cache
        s.execute(update(models.Episode).where(models.Episode.id == eid).values(truncated=True))

    async def play():
        with pytest.raises(Conflict, match="over"):
            await step_async(db, commits, lives, eid, 1, "DOWN", None, kinds=API)
        await commits.close()

    _run(play())
    assert _stored(db, eid) == [] and commits.committed == 0


def test_a_failed_flush_answers_its_steps_by_the_slow_path(db, monkeypatch):
    lives, commits = LiveEpisodes(64), StepCommits(db)
    ids = _episodes(db, lives, 3)

    def broken(*_args, **_kwargs):
        raise RuntimeError("the database went away")

    monkeypatch.setattr(StepCommits, "_sqlite_statements" if db.is_sqlite else "_pg_connection", broken)

    async def play():
        answers = await asyncio.gather(*(step_async(db, commits, lives, e, 1, "DOWN", None, kinds=API) for e in ids))
        await commits.close()
        return answers

    answers = _run(play())
    assert [s.seq for _, s in answers] == [1, 1, 1]
    assert all([r[1] for r in _stored(db, e)] == [1] for e in ids) and commits.committed == 0
