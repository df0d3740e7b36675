"""The app factory: `create_app(settings)` wires the database, live episodes, jobs and routers."""

from __future__ import annotations

import contextlib
import json
import logging
import secrets
import sys

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from studies.protocol import ProtocolError, bundled_protocol
from vsearch_core import __version__
from vsearch_core.envs.specs import SpecError

from . import models
from .db import Database
from .jobs import JobRunner
from .live import LiveEpisodes
from .schemas import Health
from .settings import Settings
from .study_store import StudyExists, create_study

log = logging.getLogger("vsearch.server")
UPLOAD_PATHS = ("/api/policies",)


class BodyTooLarge(Exception):
    pass


class BodyLimit:
    """Refuse request bodies over a size limit with 413, whether or not Content-Length is sent."""

    def __init__(self, app, json_limit: int, upload_limit: int):
        self.app = app
        self.json_limit = json_limit
        self.upload_limit = upload_limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        limit = self.upload_limit if scope["path"].rstrip("/") in UPLOAD_PATHS else self.json_limit
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    length = int(value)
                except ValueError:
                    return await _send_json(send, 400, "Content-Length is not an integer")
                if length > limit:
                    return await _send_json(send, 413, f"request body too large: {length} bytes, the limit is {limit}")
        received = 0
        started = False
        refused = False

        async def limited_receive():
            nonlocal received, refused
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    if not started and not refused:
                        # answer now: the framework would turn the exception below into a vaguer 400
                        refused = True
                        await _send_json(send, 413, f"request body too large: the limit is {limit} bytes")
                    raise BodyTooLarge()
            return message

        async def tracking_send(message):
            nonlocal started
            if refused:
                return  # the 413 has been sent; drop whatever the app answers after the failed read
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except BodyTooLarge:
            if not started and not refused:
                await _send_json(send, 413, f"request body too large: the limit is {limit} bytes")


async def _send_json(send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


def _validation_message(errors) -> str:
    parts = []
    for e in errors[:5]:
        loc = ".".join(str(x) for x in e.get("loc", ()) if x != "body") or "body"
        parts.append(f"{loc}: {e.get('msg', 'invalid')}")
    return "invalid request: " + "; ".join(parts)


def admin_token(db: Database, settings: Settings) -> tuple[str, bool]:
    """The admin token from settings, else the one stored in the database, else a new one (True)."""
    if settings.admin_token:
        return settings.admin_token, False
    with db.session() as session:
        row = session.get(models.ServerConfig, "admin_token")
        if row is not None:
            return row.value, False
        token = secrets.token_urlsafe(24)
        try:
            with db.writing():
                session.add(models.ServerConfig(key="admin_token", value=token))
                session.commit()
        except IntegrityError:  # another worker generated it first
            session.rollback()
            return session.get(models.ServerConfig, "admin_token").value, False
        return token, True


def ensure_demo_study(db: Database) -> None:
    """The `demo` study from studies/protocols/demo.toml, created on the first start."""
    with db.session() as session:
        if session.scalar(select(models.Study.id).where(models.Study.slug == "demo")) is not None:
            return
        if session.get(models.ServerConfig, "demo_created") is not None:
            return  # created once before and since removed on purpose
        _, text = bundled_protocol("demo")
        try:
            create_study(db, session, text)
        except StudyExists:
            return
        with contextlib.suppress(IntegrityError), db.writing():
            session.add(models.ServerConfig(key="demo_created", value="1"))
            session.commit()


def init_database(settings: Settings) -> tuple[Database, str, bool]:
    db = Database(settings.database_url, sqlite_synchronous=settings.sqlite_synchronous)
    db.create_all()
    token, generated = admin_token(db, settings)
    if settings.create_demo:
        ensure_demo_study(db)
    return db, token, generated


def create_app(settings: Settings | None = None) -> FastAPI:
    """The FastAPI app over `settings.database_url` (tables and the demo study are created here)."""
    settings = settings or Settings()
    db, token, generated = init_database(settings)
    data_dir = settings.resolved_data_dir()
    jobs = JobRunner(db, data_dir)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        if generated and not app.state.token_announced:
            print(f"vsearch: generated admin token {token} (stored in the database)", file=sys.stderr, flush=True)
        if settings.threads:
            import anyio.to_thread

            anyio.to_thread.current_default_thread_limiter().total_tokens = settings.threads
        jobs.start()
        resumed = jobs.pickup() if settings.jobs_recovered else jobs.recover(settings.resume_jobs)
        if resumed and not settings.jobs_recovered:
            log.warning("%s %d unfinished evaluation job(s) from a previous run",
                        "resuming" if settings.resume_jobs else "marked failed", len(resumed))
        yield
        jobs.stop()
        db.dispose()

    app = FastAPI(
        title="vsearch",
        version=__version__,
        description="Visual search with RL agents and with people: environments, episodes, evaluations, "
                    "replays and human studies. Contract: docs/API.md.",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.db = db
    app.state.admin_token = token
    app.state.admin_token_generated = generated
    app.state.token_announced = False  # `vsearch serve` prints the token itself
    app.state.lives = LiveEpisodes(settings.live_episodes)
    app.state.jobs = jobs
    app.state.data_dir = data_dir

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        errors = [{"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))}
                  for e in exc.errors()]
        return JSONResponse({"detail": _validation_message(exc.errors()), "errors": errors}, status_code=422)

    @app.exception_handler(SpecError)
    async def _spec(request: Request, exc: SpecError):
        return JSONResponse({"detail": str(exc)}, status_code=422)

    @app.exception_handler(ProtocolError)
    async def _protocol(request: Request, exc: ProtocolError):
        return JSONResponse({"detail": f"invalid protocol: {exc}"}, status_code=422)

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return JSONResponse({"detail": "internal server error (a bug: please report it)"}, status_code=500)

    @app.get("/api/health", response_model=Health, tags=["meta"])
    def health() -> Health:
        return Health(status="ok", version=__version__)

    from .routers import admin, envs, episodes, evaluations, pages, policies, replays, results, session, studies

    for module in (envs, episodes, policies, evaluations, replays, results, studies, session, admin):
        app.include_router(module.router, prefix="/api")
    app.include_router(pages.router)
    app.add_middleware(BodyLimit, json_limit=settings.json_body_limit, upload_limit=settings.upload_limit)
    return app
