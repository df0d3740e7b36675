"""The step transaction: a cached engine's step costs two statements, and a stale cache falls back safely."""

import numpy as np
from sqlalchemy import event, select

from server import models
from server.db import Database
from server.live import LiveEpisodes, current_view, new_engine
from server.migrate import upgrade
from server.services.episodes import start_episode
from server.steps import apply_step
from vsearch_core.envs.specs import make_spec

LEVEL = 1_000_000_000


def _database(tmp_path) -> Database:
    url = f"sqlite:///{tmp_path / 'steps.db'}"
    db = Database(url)
    upgrade(db.engine, url)
    return db


def _episode(db, lives):
    ep, engine = start_episode(make_spec("gaussian"), LEVEL, kind="api")
    with db.session() as s, db.transaction(s):
        s.add(ep)
    lives.put(ep.id, engine)
    return ep.id


def test_a_cached_step_is_one_update_and_one_insert(tmp_path):
    db, lives = _database(tmp_path), LiveEpisodes(8)
    eid = _episode(db, lives)
    statements = []
    event.listen(db.engine, "before_cursor_execute", lambda *a: statements.append(a[2].split()[0]))
    with db.session() as s:
        for seq in range(1, 6):
            statements.clear()
            _, step = apply_step(db, s, lives, eid, seq, "DOWN", None, kinds=("api",))
            assert step.seq == seq and statements == ["UPDATE", "INSERT"], statements


def test_two_workers_stepping_one_episode_store_every_step_once_in_order(tmp_path):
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


def test_a_cache_a_step_behind_the_row_answers_the_stored_step(tmp_path):
    """Both workers' engines stand at step 1; the first commits step 2, then the second is sent the same
    seq (a client's retry landing on the other worker): its engine is stale, so it answers the stored step."""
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
        assert second.get(eid).engine is None  # stepped past the row, so dropped
        assert s.scalar(select(models.Episode.step).where(models.Episode.id == eid)) == 2
        assert len(list(s.scalars(select(models.Step.seq).where(models.Step.episode_id == eid)))) == 2
