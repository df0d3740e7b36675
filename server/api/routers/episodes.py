"""Episodes over the API: create one on (env, level), step it by seq, or have an agent play it."""

from __future__ import annotations

import asyncio
import json
import logging
import math

from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from sqlalchemy import select

from server.api.deps import ComputeDep, DbDep, LivesDep, SessionDep, SettingsDep, is_admin, limit_episodes
from server.api.hotpath import json_answer, openapi_body, read_json
from server.api.security import client_key
from server.core import models
from server.core.errors import DomainError, RateLimited, Refused
from server.core.live import current_view, known_nbytes, spec_nbytes
from server.schemas import AgentPlay, EpisodeCreate, EpisodePublic, StepCreate, StepPublic, StepRecord
from server.services.episodes import (
    API_KINDS,
    api_episode,
    begin_play,
    complete_play,
    episode_public,
    fail_play,
    get_play,
    grid_arg,
    play_public,
    play_spec,
    start_episode,
    store_agent_episode,
)
from server.services.players import check_agent
from server.services.steps import step_async
from server.services.study_store import level_is_private
from vsearch_core.engine import Action
from vsearch_core.envs.specs import STUDY_LEVEL_START, SpecError, make_spec
from vsearch_core.viz import encode_png

router = APIRouter(prefix="/episodes", tags=["episodes"])
log = logging.getLogger("vsearch.server")
PNG = {"content": {"image/png": {}}, "description": "a PNG image"}


@router.post("", status_code=201, response_model=EpisodePublic,
             responses={202: {"model": AgentPlay, "description": "the agent plays on: poll the play's url"},
                        429: {"description": "this client's episode quota is spent (Retry-After)"},
                        503: {"description": "the agent players are busy (Retry-After)"}})
async def create_episode(body: EpisodeCreate, request: Request, db: DbDep, session: SessionDep, lives: LivesDep,
                         settings: SettingsDep, compute: ComputeDep) -> EpisodePublic:
    """Start an episode on (env, level); with `agent`, that agent plays it to the end (in the agent pool).

    An agent episode that ends within `agent_wait_s` (1 s) is answered 201 with the episode; one
    that plays on is answered 202 with a play whose `url` says `done` and gives the episode
    once it is stored."""
    spec = play_spec(body, is_admin=is_admin(request), settings=settings)
    if body.level >= STUDY_LEVEL_START and not is_admin(request) and level_is_private(session, body.level):
        raise HTTPException(403, "levels from 2**62 up belong to human studies and are private; "
                                 "play a training level, or a test level (from 1000000000)")
    if not is_admin(request):
        # refused already: a flood of refused requests costs no thread and no write
        client = client_key(request)
        known = request.app.state.episode_buckets.refused(client)
        if known is not None:
            raise RateLimited(f"too many episodes from this client; retry in {math.ceil(known)} s", known)
        size = known_nbytes(spec) if body.agent is None and max(spec.grid) > settings.free_grid_max else None
        known = None if size is None else request.app.state.big_episode_bytes.refused(client, size)
        if known is not None:
            raise _bytes_refusal(spec, settings, size, known)
        await run_in_threadpool(limit_episodes, request)  # a write transaction: never on the event loop
    if body.agent is None:
        if is_admin(request):
            return await run_in_threadpool(_start_api_episode, spec, body.level, db, session, lives)
        await run_in_threadpool(_spend_big_episode_bytes, request, spec, settings)
        async with _anonymous_builds(request, settings):  # waits here, holding no request thread
            return await run_in_threadpool(_start_api_episode, spec, body.level, db, session, lives)
    playing = asyncio.ensure_future(compute.play(
        spec.name, tuple(spec.grid), body.agent, None, body.level, body.seed, body.deterministic,
        check=lambda: check_agent(session, settings.resolved_data_dir(), body.agent, spec)))
    await asyncio.wait({playing}, timeout=settings.agent_wait_s)
    if playing.done():
        return await run_in_threadpool(store_agent_episode, playing.result(), db, session)
    play = await run_in_threadpool(begin_play, db, session, spec, body.agent, body.level)
    background = request.app.state.background  # held here until done, so the task is not collected
    task = asyncio.create_task(_finish_play(db, play.id, playing))
    background.add(task)
    task.add_done_callback(background.discard)
    answer = await run_in_threadpool(play_public, session, play)
    return JSONResponse(answer.model_dump(), status_code=202, headers={"Location": answer.url})


async def _finish_play(db, play_id: str, playing: asyncio.Future) -> None:
    """Store a play's episode when its agent is done, or record why it failed."""
    try:
        rows = await playing
    except (DomainError, Refused, HTTPException, SpecError) as err:
        await run_in_threadpool(fail_play, db, play_id, getattr(err, "detail", None) or str(err))
        return
    except Exception as err:  # a background task has no caller: whatever broke is recorded on the play
        log.exception("agent play %s failed", play_id)
        await run_in_threadpool(fail_play, db, play_id, f"{type(err).__name__}: {err}")
        return
    await run_in_threadpool(complete_play, db, play_id, rows)


@router.get("/plays/{play_id}", response_model=AgentPlay)
def read_play(play_id: str, session: SessionDep) -> AgentPlay:
    """An agent episode answered 202: `playing`, then `done` with the episode, or `failed` with why."""
    return get_play(session, play_id)


def _start_api_episode(spec, level: int, db, session, lives) -> EpisodePublic:
    episode, engine = start_episode(spec, level, kind=models.EpisodeKind.API)
    with db.transaction(session):
        session.add(episode)
    lives.put(episode.id, engine, episode.kind)
    return episode_public(episode)


def _spend_big_episode_bytes(request: Request, spec, settings) -> None:
    """An anonymous grid above `free_grid_max` spends its engine's bytes from the client's budget (429 beyond)."""
    if max(spec.grid) <= settings.free_grid_max:
        return
    size = spec_nbytes(spec)
    budget = request.app.state.big_episode_bytes
    wait = budget.take(client_key(request), size)
    if wait is not None:
        raise _bytes_refusal(spec, settings, size, wait)


PEEK_BYTES = 4096  # an episode request's body is under 200 bytes; a larger one is left to the route


class KnownRefusals:
    """The anonymous POST /api/episodes this worker already knows it must refuse, answered before routing.

    A client refused the episode quota, or the big-grid byte budget for the grid it asks for, is refused
    again from memory until it may retry (the route itself checks the same, later). Here that costs no
    router, no body model, no dependencies: on one worker, a one-address flood of refused 20x20
    episodes spent 36 % of the event loop's time routing refusals. The byte budget depends on the grid,
    so the body of a client it has refused is read (and handed on unchanged); anything this does not
    read plainly as an episode it would refuse goes on to the route, which answers it in full.
    """

    def __init__(self, episodes, big_bytes, settings):
        self.episodes, self.big_bytes, self.settings = episodes, big_bytes, settings

    async def __call__(self, client: str, receive) -> tuple[RateLimited | None, object]:
        """(the refusal or None, the receive callable the app must read the body from)."""
        wait = self.episodes.refused(client)
        if wait is not None:
            return RateLimited(f"too many episodes from this client; retry in {math.ceil(wait)} s", wait), receive
        if self.big_bytes.refused(client, math.inf) is None:  # no byte refusal now: nothing to read for
            return None, receive
        messages, body = [], b""
        try:  # a body trickled in slowly is left to the body limit's own deadline
            async with asyncio.timeout(self.settings.body_timeout):
                while len(body) <= PEEK_BYTES:
                    message = await receive()
                    messages.append(message)
                    body += message.get("body", b"")
                    if message["type"] != "http.request" or not message.get("more_body", False):
                        break
        except TimeoutError:
            pass
        replay = _replaying(messages, receive)
        if messages and messages[-1].get("more_body", False):
            return None, replay
        try:
            asked = json.loads(body)
            spec = make_spec(asked["env"], grid_arg(asked.get("grid")))
            level = asked["level"]
            plain = asked.get("agent") is None and type(level) is int and 0 <= level < STUDY_LEVEL_START
        except (ValueError, TypeError, KeyError, AttributeError, SpecError):
            return None, replay
        size = known_nbytes(spec) if plain and max(spec.grid) > self.settings.free_grid_max else None
        wait = None if size is None else self.big_bytes.refused(client, size)
        return (None if wait is None else _bytes_refusal(spec, self.settings, size, wait)), replay


def _replaying(messages: list[dict], receive):
    """A receive that gives `messages` again, then goes on with `receive`."""
    pending = list(messages)

    async def replay():
        return pending.pop(0) if pending else await receive()

    return replay


def _bytes_refusal(spec, settings, size: int, wait: float) -> RateLimited:
    return RateLimited(f"grids larger than {settings.free_grid_max}x{settings.free_grid_max} without the admin "
                       f"token may take {settings.big_episode_bytes_per_minute / 2**20:.0f} MB of live engines a "
                       f"minute per client (a {spec.grid[0]}x{spec.grid[1]} {spec.name} engine counts "
                       f"{size / 2**20:.0f} MB); retry in {math.ceil(wait)} s", wait)


def _anonymous_builds(request: Request, settings) -> asyncio.Semaphore:
    """This worker's bound on anonymous engine builds at once (`anonymous_builds`)."""
    state = request.app.state
    semaphore = getattr(state, "anonymous_builds", None)
    if semaphore is None:
        semaphore = state.anonymous_builds = asyncio.Semaphore(max(1, int(settings.anonymous_builds)))
    return semaphore


@router.get("/{episode_id}", response_model=EpisodePublic)
def get_episode(episode_id: str, session: SessionDep) -> EpisodePublic:
    return episode_public(api_episode(session, episode_id))


@router.get("/{episode_id}/view.png", response_class=Response, responses={200: PNG})
def episode_view(episode_id: str, session: SessionDep, lives: LivesDep) -> Response:
    """The current 64×64 view."""
    e = api_episode(session, episode_id)
    return Response(encode_png(current_view(session, lives, e)), media_type="image/png",
                    headers={"Cache-Control": "no-store"})


@router.post("/{episode_id}/steps", response_model=StepPublic, openapi_extra=openapi_body(StepCreate))
async def step_episode(episode_id: str, request: Request) -> Response:
    """One action; `seq` must be the steps so far plus one. Re-sending the last seq returns its stored answer."""
    body = await read_json(request, StepCreate)
    state = request.app.state
    _, step = await step_async(state.db, state.commits, state.lives, episode_id, body.seq, body.action,
                               body.client_ts, kinds=API_KINDS)
    return json_answer({"seq": step.seq, "position": [int(step.row), int(step.col)], "reward": float(step.reward),
                        "found": int(step.found), "step": step.seq, "terminated": bool(step.terminated),
                        "truncated": bool(step.truncated)})


@router.get("/{episode_id}/steps", response_model=list[StepRecord])
def list_steps(episode_id: str, session: SessionDep) -> list[StepRecord]:
    """Every committed step of an episode, in seq order."""
    api_episode(session, episode_id)
    rows = session.scalars(select(models.Step).where(models.Step.episode_id == episode_id).order_by(models.Step.seq))
    return [StepRecord(seq=s.seq, action=Action(s.action).name, position=[s.row, s.col], found=s.found,
                       server_ts=s.server_ts, client_ts=s.client_ts) for s in rows]
