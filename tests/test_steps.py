"""The careful step path (server.services.steps.apply_step): stale caches, retries and races are answered right."""

import threading
import time

import numpy as np
import pytest
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)
from sqlalchemy import event, func, select

from server.core import models
from server.core.db import Database
from server.core.errors import NotFound
from server.core.live import LiveEpisodes, current_view, new_engine
from server.core.migrate import upgrade
from server.services.episodes import start_episode
from server.services.steps import apply_step
from vsearch_core.envs.specs import make_spec

LEVEL = 1_000_000_000


@pytest.fixture(params=["sqlite", "postgres"])
def backend(request, tmp_path):
    """The database URL the step tests run on: a SQLite file, then a throwaway PostgreSQL server
    (where the cached step is one statement; tests/postgres_server.py)."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'steps.db'}"
    return new_database(request.getfixturevalue("postgres"))


@pytest.fixture
def _database(backend):
    def make(_tmp_path=None) -> Database:
        db = Database(backend)
        upgrade(db.engine, backend)
        return db
    return make


def _episode(db, lives):
    ep, engine = start_episode(make_spec("gaussian"), LEVEL, kind="api")
    with db.session() as s, db.transaction(s):
        s.add(ep)
    lives.put(ep.id, engine)
    return ep.id


def test_the_careful_path_reads_the_row_then_stores_each_step_in_order(tmp_path, _database):
    db, lives = _database(tmp_path), LiveEpisodes(8)
    eid = _episode(db, lives)
    statements = []
    event.listen(db.engine, "before_cursor_execute", lambda *a: statements.append(a[2].split()[0]))
    with db.session() as s:
        for seq in range(1, 6):
            statements.clear()
            _, step = apply_step(db, s, lives, eid, seq, "DOWN", None, kinds=("api",))
            assert step.seq == seq and statements[0] == "SELECT" and "INSERT" in statements, statements
        rows = s.execute(select(models.Step.seq, models.Step.row).where(models.Step.episode_id == eid)
                         .order_by(models.Step.seq)).all()
        assert [r.seq for r in rows] == [1, 2, 3, 4, 5] and s.get(models.Episode, eid).step == 5


def test_two_workers_stepping_one_episode_store_every_step_once_in_order(tmp_path, _database):
    """Two caches (two worker processes) take turns: each finds its engine stale and rebuilds it."""
    db = _database(tmp_path)
    first, second = LiveEpisodes(8), LiveEpisodes(8)
    eid = _episode(db, first)
    actions = ["DOWN", "RIGHT", "DOWN", "UP", "LEFT", "RIGHT", "DOWN", "DOWN"]
    answers = []
    with db.session() as s:
        for seq, action in enumerate(actions, start=1):
            lives = first if seq % 2 else second
            answers.append(apply_step(db, s, lives, eid, seq, action, None, kinds=("api",))[1])
        rows = list(s.execute(select(models.Step.seq, models.Step.row, models.Step.col)
                              .where(models.Step.episode_id == eid).order_by(models.Step.seq)))
        episode = s.get(models.Episode, eid)
    reference = new_engine(make_spec("gaussian"), LEVEL)
    expected = []
    for a in actions:
        result = reference.step(np.array([["UP", "DOWN", "LEFT", "RIGHT"].index(a)], dtype=np.int64))
        expected.append(tuple(int(v) for v in result.position[0]))
    assert [(r.row, r.col) for r in answers] == expected
    assert [(r, c) for _, r, c in rows] == expected and [q for q, _, _ in rows] == list(range(1, len(actions) + 1))
    assert episode.step == len(actions) and (episode.row, episode.col) == expected[-1]


def test_a_cache_a_step_behind_the_row_answers_the_stored_step(tmp_path, _database):
    """Both workers' engines stand at step 1; the first commits step 2, then the second is sent the same
    seq (a client's retry landing on the other worker): the row says step 2, so it answers the stored step."""
    db = _database(tmp_path)
    first, second = LiveEpisodes(8), LiveEpisodes(8)
    eid = _episode(db, first)
    with db.session() as s:
        apply_step(db, s, first, eid, 1, "DOWN", None, kinds=("api",))
        current_view(s, second, s.get(models.Episode, eid))  # the second worker's engine, built at step 1
        assert int(second.get(eid).engine.steps[0]) == 1
        _, stored = apply_step(db, s, first, eid, 2, "RIGHT", None, kinds=("api",))
        _, again = apply_step(db, s, second, eid, 2, "RIGHT", None, kinds=("api",))
        assert (again.seq, again.row, again.col) == (stored.seq, stored.row, stored.col)
        assert int(second.get(eid).engine.steps[0]) == 1  # the row was read first: the stale engine was not stepped
        assert s.scalar(select(models.Episode.step).where(models.Episode.id == eid)) == 2
        assert len(list(s.scalars(select(models.Step.seq).where(models.Step.episode_id == eid)))) == 2


def test_a_cached_engine_of_another_kind_is_not_stepped(tmp_path, _database):
    """The kind is checked on the row: a participant's cached episode is not the API's."""
    db, lives = _database(tmp_path), LiveEpisodes(8)
    eid = _episode(db, lives)
    with db.session() as s:
        try:
            apply_step(db, s, lives, eid, 1, "DOWN", None, kinds=("practice", "trial"))
        except NotFound:
            pass
        else:
            raise AssertionError("stepped an episode of another kind")
        assert s.scalar(select(models.Episode.step).where(models.Episode.id == eid)) == 0
        assert s.scalar(select(func.count()).select_from(models.Step).where(models.Step.episode_id == eid)) == 0
        _, step = apply_step(db, s, lives, eid, 1, "DOWN", None, kinds=("api",))  # its own kind still steps it
        assert step.seq == 1


def test_writers_of_two_processes_queue_on_the_lock_file(tmp_path):
    """Two Database objects open the lock file separately, as two worker processes do: one waits for the other."""
    url = f"sqlite:///{tmp_path / 'lock.db'}"
    first, second = Database(url), Database(url)
    order = []
    inside = threading.Event()

    def hold():
        with first.writing():
            inside.set()
            time.sleep(0.3)
            order.append("first out")

    thread = threading.Thread(target=hold)
    thread.start()
    assert inside.wait(5)
    with second.writing():
        order.append("second in")
    thread.join()
    assert order == ["first out", "second in"]  # how long it waits: benchmarks/hardening_timings.py
    assert (tmp_path / "lock.db-writer.lock").exists()
    first.dispose()
    second.dispose()


def test_the_server_checkpoints_the_wal_from_its_own_thread(tmp_path):
    """Commits leave the WAL alone (no checkpoint inside a writer's lock); the background thread copies it back."""
    path = tmp_path / "wal.db"
    db = Database(f"sqlite:///{path}", background_checkpoints=True)
    upgrade(db.engine, db.url)
    with db.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA wal_autocheckpoint").scalar() == 0
    lives = LiveEpisodes(8)
    for _ in range(30):
        _episode(db, lives)
    wal = path.with_name(path.name + "-wal")
    size_before = path.stat().st_size
    assert wal.stat().st_size > 0
    db.start_checkpoints(every_s=0.05)
    deadline = time.time() + 10
    while path.stat().st_size == size_before and time.time() < deadline:
        time.sleep(0.05)
    db.dispose()
    assert path.stat().st_size > size_before  # the episodes reached the database file itself
    with Database(f"sqlite:///{path}").session() as s:
        assert s.scalar(select(func.count()).select_from(models.Episode)) == 30
