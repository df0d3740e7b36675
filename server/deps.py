"""Dependency aliases for the routers (FastAPI template habit)."""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Path, Query, Request
from sqlalchemy import select
from sqlalchemy.orm import Session

from . import models
from .caches import Caches
from .db import Database
from .jobs import JobRunner
from .live import LiveEpisodes
from .settings import Settings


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


def token_hash(token: str) -> str:
    """What the server keeps of the admin token: its SHA-256 (the token itself is never stored)."""
    return hashlib.sha256(token.strip().encode()).hexdigest()


def admin_authorized(expected_hash: str, authorization: str | None) -> bool:
    """Whether an Authorization header carries the admin token (compared in constant time)."""
    scheme, _, token = (authorization or "").partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        return False
    return hmac.compare_digest(token_hash(token).encode(), expected_hash.encode())


ADMIN_COOKIE = "vsearch_admin"


def admin_cookie_value(expected_hash: str) -> str:
    """What the /admin login cookie holds: derived from the token's hash, never the token itself."""
    return hashlib.sha256(f"vsearch-admin-cookie:{expected_hash}".encode()).hexdigest()


def is_admin(request: Request) -> bool:
    """The admin token as a bearer header, or the cookie of an /admin login."""
    expected = request.app.state.admin_token_hash
    if admin_authorized(expected, request.headers.get("authorization")):
        return True
    cookie = request.cookies.get(ADMIN_COOKIE)
    return bool(cookie) and hmac.compare_digest(cookie.encode(), admin_cookie_value(expected).encode())


def require_admin(request: Request, authorization: Annotated[str | None, Header()] = None) -> None:
    """Admin endpoints take `Authorization: Bearer <admin token>` (or the cookie of an /admin login)."""
    if not is_admin(request):
        raise HTTPException(401, "admin token required: send 'Authorization: Bearer <token>'",
                            headers={"WWW-Authenticate": "Bearer"})


AdminDep = Annotated[None, Depends(require_admin)]


def participant_of(session: Session, token: str | None) -> models.Participant:
    """The participant whose token this is; 401 without a token or for an unknown one."""
    if not token:
        raise HTTPException(401, "participant token required: send the X-Participant-Token header from join")
    participant = session.scalar(select(models.Participant).where(models.Participant.token == token))
    if participant is None:
        raise HTTPException(401, "unknown participant token; join the study again with your participant id")
    return participant


PARTICIPANT_TOKEN_MAX = 128
ParticipantToken = Annotated[str | None, Header(max_length=PARTICIPANT_TOKEN_MAX)]


def current_participant(session: SessionDep, x_participant_token: ParticipantToken = None) -> models.Participant:
    return participant_of(session, x_participant_token)


def current_participant_or_query(
    session: SessionDep,
    x_participant_token: ParticipantToken = None,
    token: Annotated[str | None, Query(max_length=128, description="the participant token, for <img> tags")] = None,
) -> models.Participant:
    return participant_of(session, x_participant_token or token)


ParticipantDep = Annotated[models.Participant, Depends(current_participant)]
ParticipantImgDep = Annotated[models.Participant, Depends(current_participant_or_query)]
