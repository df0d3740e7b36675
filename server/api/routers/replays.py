"""Recorded episodes: the replay data, the scene with the path drawn, and spatial memory maps."""

from __future__ import annotations

import contextlib
import random
import threading
from collections import OrderedDict
from dataclasses import asdict
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, HTTPException, Path, Query, Request, Response
from fastapi.responses import RedirectResponse
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from server.api.deps import AdminDep, CachesDep, ComputeDep, DbDep, SessionDep, SettingsDep, is_admin
from server.core import models
from server.schemas import ReplayPublic, ReplayRef, ReplaySummary
from server.services.scenes import scene_png
from server.services.study_store import level_is_private
from vsearch_core.behaviour import episode_behaviour
from vsearch_core.envs.specs import STUDY_LEVEL_START, TEST_LEVEL_START, make_spec
from vsearch_core.replay import Replay, memory_from_bytes
from vsearch_core.viz import encode_png, pca_colour_maps, upscale_map

router = APIRouter(prefix="/replays", tags=["replays"])
PNG = {200: {"content": {"image/png": {}}, "description": "a PNG image"}}


class _MapCache:
    """PCA colour maps per replay: the basis is fitted over the whole episode once."""

    def __init__(self, size: int = 8):
        self.size = size
        self._maps: OrderedDict[str, np.ndarray] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, replay_id: str, blob: bytes) -> np.ndarray:
        with self._lock:
            if replay_id in self._maps:
                self._maps.move_to_end(replay_id)
                return self._maps[replay_id]
        maps = pca_colour_maps(memory_from_bytes(blob))
        with self._lock:
            self._maps[replay_id] = maps
            while len(self._maps) > self.size:
                self._maps.popitem(last=False)
        return maps


_memory_maps = _MapCache()


def get_replay(session, replay_id: str) -> models.Replay:
    r = session.get(models.Replay, replay_id)
    if r is None:
        raise HTTPException(404, "no such replay")
    return r


def visible_replay(session, request: Request, replay_id: str) -> models.Replay:
    """A replay the caller may see: one on a private study level is the admin's only (404 to anyone else)."""
    r = get_replay(session, replay_id)
    if level_is_private(session, r.level) and not is_admin(request):
        raise HTTPException(404, "no such replay")
    return r


def summary(r: models.Replay) -> ReplaySummary:
    return ReplaySummary(id=r.id, env=r.env, level=r.level, player=r.player, agent=r.agent, steps=r.steps,
                         success=r.success, spl=r.spl, has_memory=r.has_memory, evaluation_id=r.evaluation_id,
                         created_at=r.created_at)


@router.get("", response_model=list[ReplaySummary])
def list_replays(
    _: AdminDep,
    session: SessionDep,
    env: Annotated[str | None, Query(max_length=32)] = None,
    level: Annotated[int | None, Query(ge=0, le=2**63 - 1)] = None,
    player: Annotated[str | None, Query(max_length=16)] = None,
    evaluation: Annotated[str | None, Query(max_length=32)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> list[ReplaySummary]:
    """All replays, newest first (admin: human replays reveal trial levels)."""
    q = select(models.Replay)
    if env is not None:
        q = q.where(models.Replay.env == env)
    if level is not None:
        q = q.where(models.Replay.level == level)
    if player is not None:
        q = q.where(models.Replay.player == player)
    if evaluation is not None:
        q = q.where(models.Replay.evaluation_id == evaluation)
    rows = session.scalars(q.order_by(models.Replay.created_at.desc()).limit(limit).offset(offset))
    return [summary(r) for r in rows]


# A fresh server records one replay for its home page's "watch an agent search" tile: the
# exhaustive sweep on a training level, so that it shows no study's trial and no test level.
SHOWCASE = ("gaussian", "exhaustive", 7)


def record_showcase(db, session) -> bool:
    """Record the showcase replay once in the database's life; False if it was recorded before."""
    from server.services.episodes import add_agent_episode
    from server.services.players import play_agent, row_values
    from server.services.recording import agent_episode_rows
    from vsearch_core.policies import make_policy

    if session.get(models.ServerConfig, "showcase_recorded") is not None:
        return False
    env, agent, level = SHOWCASE
    spec = make_spec(env)
    episode, steps, replay = agent_episode_rows(spec, play_agent(spec, make_policy(agent, spec, seed=0), level, 0), agent)
    with contextlib.suppress(IntegrityError), db.writing():
        session.add(models.ServerConfig(key="showcase_recorded", value="1"))
        add_agent_episode(session, {"episode": row_values(episode), "steps": steps, "replay": row_values(replay)})
        session.commit()
    return True


@router.get("/random", response_model=ReplayRef, responses={307: {"description": "redirect to the replay page"}})
def random_replay(request: Request, session: SessionDep, db: DbDep,
                  player: Annotated[Literal["agent"], Query()] = "agent",
                  env: Annotated[str | None, Query(max_length=32)] = None):
    """A random agent replay: JSON `{"id", "url"}`, or a redirect to its page for a browser."""
    # never a study's level: the tile is public, and study levels are private (or few, once published)
    q = select(models.Replay.id).where(models.Replay.player == player, models.Replay.level < STUDY_LEVEL_START)
    if env is not None:
        q = q.where(models.Replay.env == env)
    n = session.scalar(select(func.count()).select_from(q.subquery())) or 0
    if n == 0 and env in (None, SHOWCASE[0]) and record_showcase(db, session):
        n = session.scalar(select(func.count()).select_from(q.subquery())) or 0
    if n == 0:
        raise HTTPException(404, "no agent replays yet: run an evaluation or POST /api/episodes with an agent")
    replay_id = session.scalar(q.order_by(models.Replay.id).offset(random.randrange(n)).limit(1))
    url = f"/replays/{replay_id}"
    if "text/html" in request.headers.get("accept", ""):
        return RedirectResponse(url, status_code=307)
    return ReplayRef(id=replay_id, url=url)


async def _replay_of(session, db, request: Request, settings, compute, spec, agent: str, level: int) -> str:
    """The newest replay of `agent` on `level`, played now (seed 0) when there is none yet."""
    from fastapi.concurrency import run_in_threadpool

    from server.api.deps import limit_episodes
    from server.services.episodes import store_agent_episode
    from server.services.players import check_agent

    found = session.scalar(select(models.Replay.id).where(
        models.Replay.env == spec.name, models.Replay.agent == agent, models.Replay.level == level,
        models.Replay.player == "agent", models.Replay.grid_h == spec.grid[0], models.Replay.grid_w == spec.grid[1])
        .order_by(models.Replay.created_at.desc()).limit(1))
    if found is not None:
        return found
    limit_episodes(request)
    rows = await compute.play(spec.name, tuple(spec.grid), agent, None, level, 0, False,
                              check=lambda: check_agent(session, settings.resolved_data_dir(), agent, spec))
    return (await run_in_threadpool(store_agent_episode, rows, db, session)).replay_id


@router.get("/watch", response_model=ReplayRef, responses={307: {"description": "redirect to the replay page"}})
async def watch(request: Request, session: SessionDep, db: DbDep, settings: SettingsDep, compute: ComputeDep,
                env: Annotated[str, Query(max_length=32)], agent: Annotated[str, Query(min_length=1, max_length=128)],
                versus: Annotated[str | None, Query(max_length=128)] = None,
                level: Annotated[int, Query(ge=TEST_LEVEL_START, lt=STUDY_LEVEL_START)] = TEST_LEVEL_START):
    """A replay of `agent` on a test level (the first by default), played on first demand; with `versus`,
    both agents on that level in compare mode. `/results` links its rows here."""
    spec = make_spec(env)
    first = await _replay_of(session, db, request, settings, compute, spec, agent, level)
    url = f"/replays/{first}"
    if versus:
        second = await _replay_of(session, db, request, settings, compute, spec, versus, level)
        url = f"/replays/compare?a={first}&b={second}"
    if "text/html" in request.headers.get("accept", ""):
        return RedirectResponse(url, status_code=307)
    return ReplayRef(id=first, url=url)


@router.get("/{replay_id}", response_model=ReplayPublic)
def read_replay(replay_id: str, request: Request, session: SessionDep) -> ReplayPublic:
    r = visible_replay(session, request, replay_id)
    behaviour = asdict(episode_behaviour(Replay.from_dict(r.data)))
    return ReplayPublic(id=r.id, created_at=r.created_at, behaviour=behaviour, **r.data)


@router.get("/{replay_id}/scene.png", response_class=Response, responses=PNG)
def replay_scene(replay_id: str, request: Request, session: SessionDep, caches: CachesDep,
                 upto: Annotated[int | None, Query(ge=0, le=100_000, description="draw only the first t steps")] = None) -> Response:
    """The full scene with the path overlaid (up to step `upto`), found events and targets marked."""
    r = visible_replay(session, request, replay_id)
    # a study level's scene never goes in a shared cache: it may be the admin's only
    cache = "private, no-store" if r.level >= STUDY_LEVEL_START else "public, max-age=3600"
    return Response(scene_png(caches, r, upto), media_type="image/png", headers={"Cache-Control": cache})


@router.get("/{replay_id}/memory/{t}.png", response_class=Response, responses=PNG)
def replay_memory(replay_id: str, request: Request, session: SessionDep, t: Annotated[int, Path(ge=0, le=100_000)],
                  cell_px: Annotated[int, Query(ge=1, le=64)] = 32) -> Response:
    """The spatial agent's map at step t as a PCA colour image (one basis for the whole episode)."""
    r = visible_replay(session, request, replay_id)
    if not r.has_memory or r.memory is None:
        raise HTTPException(404, "this replay has no memory maps (only spatial agents record them)")
    maps = _memory_maps.get(r.id, r.memory)
    if t >= maps.shape[0]:
        raise HTTPException(404, f"step {t} is past the end of this replay (0..{maps.shape[0] - 1})")
    return Response(encode_png(upscale_map(maps[t], cell_px)), media_type="image/png",
                    headers={"Cache-Control": "public, max-age=3600"})

