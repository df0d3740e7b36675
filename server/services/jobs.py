"""Evaluation jobs: persisted rows, run one at a time per lane in a worker thread, off the event loop.

A job records a replay of every episode it plays and its progress as it goes. After
a restart, jobs left queued or running are run again from the start (their partial
replays are dropped first), or marked failed when resuming is switched off.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import queue
import threading
import time
import traceback
from pathlib import Path

from sqlalchemy import delete, select, update

from server.core import models
from server.core.db import Database
from server.services.players import resolve_agent
from server.services.recording import agent_episode_rows
from vsearch_core.envs.specs import SpecError, make_spec
from vsearch_core.evaluation import evaluate

log = logging.getLogger("vsearch.jobs")
PROGRESS_EVERY_S = 0.5
REPLAYS_PER_COMMIT = 20


PRIORITY, ANONYMOUS = "priority", "anonymous"


def lane_of(client: str | None, study_id: int | None) -> str:
    """Which lane a job runs in: the admin's and studies' own, or the anonymous one."""
    return PRIORITY if client == "admin" or study_id is not None else ANONYMOUS


class JobRunner:
    """Two threads, each fed by a queue of evaluation ids: one lane for the admin's and studies' jobs and one
    for anonymous jobs, so an admin's study evaluation never waits behind anonymous work. Each job runs in
    the agent pool when given one."""

    def __init__(self, db: Database, data_dir: Path, compute=None):
        self.db = db
        self.data_dir = data_dir
        self.compute = compute
        self._queues: dict[str, queue.Queue[str | None]] = {PRIORITY: queue.Queue(), ANONYMOUS: queue.Queue()}
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()

    def start(self) -> None:
        if not self._threads:
            for lane, q in self._queues.items():
                thread = threading.Thread(target=self._loop, args=(q,), name=f"vsearch-jobs-{lane}", daemon=True)
                thread.start()
                self._threads.append(thread)

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        for q in self._queues.values():
            q.put(None)
        for thread in self._threads:
            thread.join(timeout)
        self._threads = []

    def submit(self, evaluation_id: str, lane: str | None = None) -> None:
        if lane is None:  # look it up: who queued the job decides its lane
            with self.db.session() as session:
                row = session.execute(select(models.Evaluation.client, models.Evaluation.study_id)
                                      .where(models.Evaluation.id == evaluation_id)).one_or_none()
            lane = PRIORITY if row is None else lane_of(*row)
        self._queues[lane].put(evaluation_id)

    def pickup(self) -> list[str]:
        """Queue every job waiting in the database (another worker may claim some first)."""
        with self.db.session() as session:
            rows = session.execute(select(models.Evaluation.id, models.Evaluation.client, models.Evaluation.study_id)
                                   .where(models.Evaluation.status == "queued")
                                   .order_by(models.Evaluation.created_at)).all()
        for i, client, study_id in rows:
            self.submit(i, lane_of(client, study_id))
        return [r[0] for r in rows]

    def recover(self, resume: bool, *, submit: bool = True) -> list[str]:
        """Deal with jobs a previous process left unfinished; returns their ids."""
        with self.db.session() as session:
            ids = list(session.scalars(
                select(models.Evaluation.id).where(models.Evaluation.status.in_(("queued", "running")))
                .order_by(models.Evaluation.created_at)
            ))
            if not ids:
                return []
            with self.db.transaction(session):
                session.execute(delete(models.Replay).where(models.Replay.evaluation_id.in_(ids)))
                if resume:
                    session.execute(update(models.Evaluation).where(models.Evaluation.id.in_(ids))
                                    .values(status="queued", done=0, started_at=None))
                else:
                    session.execute(update(models.Evaluation).where(models.Evaluation.id.in_(ids)).values(
                        status="failed", error="the server stopped before this job finished", finished_at=models.utcnow()))
        if resume and submit:
            for i in ids:
                self.submit(i)
        return ids

    def _loop(self, jobs: queue.Queue) -> None:
        while not self._stop.is_set():
            job_id = jobs.get()
            if job_id is None:
                break
            try:
                if self.compute is not None:
                    self.compute.run_job(self.db, job_id)
                else:
                    self.run(job_id)
            except Exception as err:  # never let one job kill the worker
                if self._stop.is_set():
                    break  # the server is stopping: the job is re-run after the restart
                log.exception("evaluation %s crashed the runner", job_id)
                with contextlib.suppress(Exception):
                    self._set(job_id, status="failed", error=f"the evaluation stopped: {type(err).__name__}",
                              finished_at=models.utcnow())

    def _set(self, job_id: str, **values) -> None:
        with self.db.session() as session, self.db.writing():
            session.execute(update(models.Evaluation).where(models.Evaluation.id == job_id).values(**values))
            session.commit()

    def _claim(self, session, job: models.Evaluation) -> bool:
        """queued -> running in one conditional UPDATE, so that a job never runs twice at once."""
        with self.db.transaction(session):
            claimed = session.execute(
                update(models.Evaluation).where(models.Evaluation.id == job.id, models.Evaluation.status == "queued")
                .values(status="running", started_at=models.utcnow(), attempts=job.attempts + 1, done=0)
            ).rowcount == 1
        return claimed

    def run(self, job_id: str) -> None:
        """Run one evaluation to the end, writing progress, replays and the metrics."""
        with self.db.session() as session:
            job = session.get(models.Evaluation, job_id)
            if job is None or not self._claim(session, job):
                return  # gone, finished, or taken by another worker process
            try:
                spec = make_spec(job.env, (job.grid_h, job.grid_w))
                seed = job.seed
                policy = resolve_agent(session, self.data_dir, job.agent, spec, seed=seed, deterministic=job.deterministic)
            except SpecError as err:
                self._set(job_id, status="failed", error=str(err), finished_at=models.utcnow())
                return
            agent = job.agent
            episodes, runs = job.episodes, job.runs
            levels = None
            if job.study_id is not None:  # a human-vs-agent comparison: the study's private trial levels
                study = session.get(models.Study, job.study_id)
                levels = list(study.protocol["trial_levels"]) if study is not None else []
                episodes = len(levels)
                # the participants' step limit, so that agent and human stop at the same step on a level
                limit = (study.protocol.get("step_limit") if study is not None else None) or spec.max_steps
                spec = dataclasses.replace(spec, max_steps=min(int(limit), spec.max_steps))

        done = 0
        last_write = time.monotonic()
        parent = os.getppid()

        def on_episode(n: int) -> None:
            nonlocal done, last_write
            if os.getppid() != parent:  # the server that started this process is gone (kill -9)
                raise SystemExit(f"evaluation {job_id}: the server process is gone")
            done += n
            if time.monotonic() - last_write >= PROGRESS_EVERY_S:
                self._set(job_id, done=done)
                last_write = time.monotonic()

        def on_run(run: int, records) -> None:
            rows = [agent_episode_rows(spec, r, agent, evaluation_id=job_id, run=run, with_episode=False)[2] for r in records]
            with self.db.session() as session:
                # small transactions, so that live steps never wait long for SQLite's write lock
                for i in range(0, len(rows), REPLAYS_PER_COMMIT):
                    with self.db.transaction(session):
                        session.add_all(rows[i:i + REPLAYS_PER_COMMIT])
            self._set(job_id, done=done)

        try:
            result = evaluate(spec, policy, episodes=episodes, runs=runs, seed=seed, levels=levels,
                              record_memory=True, on_episode_done=on_episode, on_run_done=on_run)
        except Exception as err:
            log.error("evaluation %s failed: %s", job_id, traceback.format_exc())
            self._set(job_id, status="failed", error=f"{type(err).__name__}: {err}", finished_at=models.utcnow())
            return
        summary = result.summary()
        summary["agent"] = agent
        summary["behaviour"] = result.behaviour()
        summary["max_steps"] = spec.max_steps  # where episodes were cut off (a study's step limit, or the env's)
        self._set(job_id, status="done", done=episodes * runs, metrics=summary, finished_at=models.utcnow())
