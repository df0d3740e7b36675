"""Dependency aliases for the routers (FastAPI template habit)."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Path, Query, Request
from sqlalchemy.orm import Session

from server.api.security import admin_via, client_key, csrf_ok
from server.core import models
from server.core.admin_auth import CSRF_HEADER, SAFE_METHODS
from server.core.caches import Caches
from server.core.db import Database
from server.core.live import LiveEpisodes
from server.core.settings import Settings
from server.services.jobs import JobRunner
from server.services.places import check_in
from server.services.sessions import participant_of


# These are `async def` although they do no I/O: FastAPI runs a sync dependency in the thread
# pool, and four thread hops per request cost more than the step itself.
async def get_db(request: Request) -> Database:
    return request.app.state.db


async def get_session(request: Request) -> AsyncIterator[Session]:
    """A session per request; it opens a connection only when first used."""
    with request.app.state.db.session() as session:
        yield session


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_lives(request: Request) -> LiveEpisodes:
    return request.app.state.lives


async def get_jobs(request: Request) -> JobRunner:
    return request.app.state.jobs


async def get_compute(request: Request):
    return request.app.state.compute


async def get_caches(request: Request) -> Caches:
    return request.app.state.caches


Slug = Annotated[str, Path(max_length=64)]  # a study's URL name in a path

DbDep = Annotated[Database, Depends(get_db)]
SessionDep = Annotated[Session, Depends(get_session)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
LivesDep = Annotated[LiveEpisodes, Depends(get_lives)]
JobsDep = Annotated[JobRunner, Depends(get_jobs)]
ComputeDep = Annotated[object, Depends(get_compute)]
CachesDep = Annotated[Caches, Depends(get_caches)]


def is_admin(request: Request) -> bool:
    """The admin token as a bearer header, or the cookie of a live /admin login; a cookie changes
    state only with its CSRF token (header X-CSRF-Token) from this server's own pages."""
    via = admin_via(request)
    if via == "cookie" and request.method not in SAFE_METHODS:
        return csrf_ok(request, request.headers.get(CSRF_HEADER))
    return via is not None


def limit_episodes(request: Request) -> None:
    """Spend one of this client's episode quota (the admin has none); raises RateLimited (429)."""
    if not is_admin(request):
        request.app.state.episode_buckets.check(client_key(request), "episodes from this client")


def require_admin(request: Request, authorization: Annotated[str | None, Header()] = None) -> None:
    """Admin endpoints take `Authorization: Bearer <admin token>` (or the cookie of an /admin login)."""
    via = admin_via(request)
    if via is None:
        raise HTTPException(401, "admin token required: send 'Authorization: Bearer <token>'",
                            headers={"WWW-Authenticate": "Bearer"})
    if via == "cookie" and request.method not in SAFE_METHODS and not csrf_ok(request, request.headers.get(CSRF_HEADER)):
        raise HTTPException(403, "a state change with the admin cookie needs the session's X-CSRF-Token header "
                                 "and a request from this server's own pages; scripts send the bearer token")


AdminDep = Annotated[None, Depends(require_admin)]


PARTICIPANT_TOKEN_MAX = 128
ParticipantToken = Annotated[str | None, Header(max_length=PARTICIPANT_TOKEN_MAX)]


def checked_in(request: Request, session: Session, token: str | None) -> models.Participant:
    """The token's participant, its request counted as activity (an idle one times out first: server.services.places)."""
    participant = participant_of(session, token)
    check_in(request.app.state.db, session, participant)
    # end the read transaction: its pooled connection would otherwise be held while the request waits
    # for a thread to run its endpoint, and 40 consents at once on PostgreSQL ran out of connections
    session.commit()
    return participant


def current_participant(request: Request, session: SessionDep,
                        x_participant_token: ParticipantToken = None) -> models.Participant:
    return checked_in(request, session, x_participant_token)


def current_participant_or_query(
    request: Request,
    session: SessionDep,
    x_participant_token: ParticipantToken = None,
    token: Annotated[str | None, Query(max_length=128, description="the participant token, for <img> tags")] = None,
) -> models.Participant:
    return checked_in(request, session, x_participant_token or token)


ParticipantDep = Annotated[models.Participant, Depends(current_participant)]
ParticipantImgDep = Annotated[models.Participant, Depends(current_participant_or_query)]
