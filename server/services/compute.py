"""The agent pool: agent episodes and evaluation jobs run in separate processes, never in a request thread.

Each process runs at a lower CPU priority than the server (`agent_nice`) with one torch
thread, so agent inference cannot hold the server's GIL or its request threads: a step
never waits behind it. A request that wants an agent episode waits for its result
without holding a request thread (the endpoint awaits the future), and at most
`agent_queue` agent episodes are accepted at once per server worker; beyond that the
answer is 503 with Retry-After.

Each process keeps its loaded policies in a small LRU (`policy_cache`), so a checkpoint
is loaded once per process, not once per play. With `agent_workers = 0`, or on an
in-memory database that other processes cannot open, the work runs in the calling
thread instead (the behaviour before the pool existed).
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from sqlalchemy.engine import make_url

from server.core.errors import Busy
from server.core.settings import Settings

log = logging.getLogger("vsearch.server")


def _watch_parent(parent: int) -> None:
    """Exit as soon as the server process is gone (even after kill -9), never outliving it."""
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(0)


def _init_process(server_pid: int, nice: int, cache_size: int) -> None:
    if os.getppid() != server_pid:  # the server died while this process was starting
        os._exit(0)
    threading.Thread(target=_watch_parent, args=(server_pid,), name="vsearch-parent-watch", daemon=True).start()
    os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = "1"
    if nice:
        try:
            os.nice(nice)
        except OSError:
            pass
    from server.services import players

    players.POLICIES.resize(cache_size)
    try:
        import torch

        torch.set_num_threads(1)
        torch.set_num_interop_threads(1)
    except (ImportError, RuntimeError):
        pass


def play_task(env: str, grid: tuple[int, int], agent: str, checkpoint: str | None, level: int, seed: int,
              deterministic: bool) -> dict[str, Any]:
    """One whole agent episode, as plain row values (episode, steps, replay) for the caller to insert."""
    from server.services.players import load_agent, play_agent, row_values
    from server.services.recording import agent_episode_rows
    from vsearch_core.envs.specs import make_spec

    spec = make_spec(env, tuple(grid))
    policy = load_agent(agent, spec, checkpoint, seed=seed, deterministic=deterministic)
    episode, steps, replay = agent_episode_rows(spec, play_agent(spec, policy, level, seed), agent)
    return {"episode": row_values(episode), "steps": steps, "replay": row_values(replay)}


_DATABASES: dict[tuple[str, str], Any] = {}


def job_task(db_url: str, sqlite_synchronous: str, data_dir: str, job_id: str) -> None:
    """Run one evaluation job in this process, on its own connection to the shared database."""
    from server.core.db import Database
    from server.services.jobs import JobRunner

    key = (db_url, sqlite_synchronous)
    db = _DATABASES.get(key)
    if db is None:
        db = _DATABASES[key] = Database(db_url, sqlite_synchronous=sqlite_synchronous)
    JobRunner(db, Path(data_dir)).run(job_id)


def _rss(pid: int) -> int:
    """Resident bytes of a process (Linux /proc; 0 where it cannot be read)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _warm() -> int:
    time.sleep(0.5)  # long enough that each warm-up call lands in a process of its own
    return os.getpid()


class AgentPool:
    def __init__(self, settings: Settings, data_dir: Path):
        self.settings = settings
        self.data_dir = Path(data_dir)
        self.workers = max(0, int(settings.agent_workers))
        url = make_url(settings.database_url)
        self.shared_db = not (url.get_backend_name() == "sqlite" and (not url.database or url.database == ":memory:"))
        self.queue_limit = max(1, int(settings.agent_queue))
        self._executor: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()
        self._inflight = 0
        self._closing = False
        self._jobs_run = 0  # evaluation jobs the current executor has run
        self.recycled = 0  # executors replaced because worn (jobs run, or a process's memory)

    @property
    def in_process(self) -> bool:
        return self.workers == 0

    def _pool(self) -> ProcessPoolExecutor:
        with self._lock:
            if self._executor is None:
                self._executor = ProcessPoolExecutor(
                    max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_init_process,
                    initargs=(os.getpid(), self.settings.agent_nice, self.settings.policy_cache))
            return self._executor

    def _broken(self, executor: ProcessPoolExecutor) -> None:
        with self._lock:
            if self._executor is executor:
                self._executor = None
        executor.shutdown(wait=False, cancel_futures=True)
        if not self._closing:
            log.error("an agent process died; the agent pool is restarted")

    def submit(self, fn, *args) -> Future:
        executor = self._pool()
        try:
            return executor.submit(fn, *args)
        except (BrokenProcessPool, RuntimeError):
            self._broken(executor)
            return self._pool().submit(fn, *args)

    def _retire_if_worn(self, executor: ProcessPoolExecutor, job: bool = False) -> None:
        """Replace the pool once it has run `agent_jobs_per_process` jobs per process, or once one of its
        processes holds more than `agent_max_rss` bytes: a Python heap keeps what a long evaluation grew.
        The old pool finishes what it has (new work goes to the new one), then its processes exit."""
        with self._lock:
            if self._executor is not executor:
                return
            if job:
                self._jobs_run += 1
            per_process = int(self.settings.agent_jobs_per_process)
            worn = per_process > 0 and self._jobs_run >= per_process * self.workers
            mark = int(self.settings.agent_max_rss)
            biggest = max((_rss(pid) for pid in list(getattr(executor, "_processes", {}) or {})), default=0)
            if not worn and not (mark > 0 and biggest > mark):
                return
            self._executor = None
            self._jobs_run = 0
            self.recycled += 1
        log.info("agent processes replaced (%d jobs run, largest process %.0f MB)", per_process * self.workers
                 if worn else 0, biggest / 2**20)
        executor.shutdown(wait=False)

    @property
    def in_flight(self) -> int:
        return self._inflight

    def process_ids(self) -> list[int]:
        executor = self._executor
        return [] if executor is None else sorted(getattr(executor, "_processes", {}) or {})

    # ---- agent episodes ------------------------------------------------------------------
    def _admit(self) -> None:
        with self._lock:
            if self._inflight >= self.queue_limit:
                raise Busy(f"the agent players are busy ({self._inflight} episodes in progress); retry shortly", 2.0)
            self._inflight += 1

    def _release(self) -> None:
        with self._lock:
            self._inflight -= 1

    async def play(self, *args, check=None) -> dict[str, Any]:
        """play_task(*args) in the pool, awaited without holding a request thread; 503 when full.

        `check` (run in a request thread once admitted) validates the request first and may
        replace the checkpoint argument (args[3]) with the path it resolves.
        """
        self._admit()  # first: a flood is refused before it costs a database lookup
        try:
            if check is not None:
                from starlette.concurrency import run_in_threadpool

                args = args[:3] + (await run_in_threadpool(check),) + args[4:]
            if self.in_process:
                from starlette.concurrency import run_in_threadpool

                return await run_in_threadpool(play_task, *args)
            executor = self._pool()
            try:
                from starlette.concurrency import run_in_threadpool

                # submitting may start a process: not on the event loop, which serves the steps
                future = await run_in_threadpool(executor.submit, play_task, *args)
                result = await asyncio.wrap_future(future)
                await run_in_threadpool(self._retire_if_worn, executor)
                return result
            except BrokenProcessPool:
                self._broken(executor)
                raise Busy("an agent process stopped while playing; retry", 2.0) from None
        finally:
            self._release()

    # ---- evaluation jobs -----------------------------------------------------------------
    def run_job(self, db, job_id: str) -> None:
        """Run a job to its end in the pool (blocking the job thread, not a request thread)."""
        if self.in_process or not self.shared_db:
            from server.services.jobs import JobRunner

            JobRunner(db, self.data_dir).run(job_id)
            return
        executor = self._pool()
        try:
            executor.submit(job_task, self.settings.database_url, self.settings.sqlite_synchronous,
                            str(self.data_dir), job_id).result()
        except BrokenProcessPool:
            self._broken(executor)
            raise
        self._retire_if_worn(executor, job=True)

    def prewarm(self) -> None:
        """Start every agent process now, in the background, so that the first agent episodes (or the
        first flood of them) do not wait for processes to start and import torch."""
        if self.in_process or self.workers == 0:
            return

        def start() -> None:
            try:
                executor = self._pool()
                futures = [executor.submit(_warm) for _ in range(self.workers)]
                for f in futures:
                    f.result(timeout=300)
            except Exception as err:  # a pool that cannot start shows up on first use, with its error
                log.warning("could not start the agent processes ahead of time: %s", err)

        threading.Thread(target=start, name="vsearch-agent-prewarm", daemon=True).start()

    def shutdown(self) -> None:
        self._closing = True
        with self._lock:
            executor, self._executor = self._executor, None
        if executor is None:
            return
        processes = list(getattr(executor, "_processes", {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        for p in processes:  # a running evaluation is re-run after the restart, so stop it now
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)
