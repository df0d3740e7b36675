"""The app factory: `create_app(settings)` wires the database, live episodes, jobs and routers."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import secrets
import sys
from dataclasses import dataclass
from pathlib import Path

import anyio.to_thread
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi_offline import FastAPIOffline
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError

from server.api.headers import SecurityHeaders
from server.api.hotpath import DirectRoutes
from server.core import logs, models
from server.core.admin_auth import AdminAuth, hash_token, revoke_all_sessions
from server.core.caches import Caches
from server.core.commits import StepCommits
from server.core.db import Database
from server.core.errors import DomainError, RateLimited, Refused
from server.core.files import private_dir, private_sqlite_file, tighten, write_private
from server.core.limits import Buckets
from server.core.live import LiveEpisodes, tune_allocator
from server.core.quotas import SharedBuckets
from server.core.settings import Settings
from server.core.shared_buckets import FileBuckets, bucket_file, shared_buckets
from server.schemas import Health
from server.services.compute import AgentPool
from server.services.episodes import recover_plays
from server.services.jobs import JobRunner
from server.services.study_store import StudyExists, create_study
from studies.protocol import ProtocolError, bundled_protocol
from vsearch_core import __version__
from vsearch_core.envs.specs import SpecError

log = logging.getLogger("vsearch.server")
UPLOAD_PATHS = ("/api/policies",)


class BodyTooLarge(Exception):
    pass


class BodyLimit:
    """Refuse request bodies over a size limit with 413, whether or not Content-Length is sent."""

    def __init__(self, app, json_limit: int, upload_limit: int, auth: AdminAuth | None = None,
                 body_timeout: float = 30.0):
        self.app = app
        self.json_limit = json_limit
        self.upload_limit = upload_limit
        self.auth = auth
        self.body_timeout = body_timeout

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        upload = scope["path"].rstrip("/") in UPLOAD_PATHS and scope.get("method") == "POST"
        if upload and self.auth is not None:
            # uploads are admin-only: refuse before a byte of the body is read
            auth = next((v for k, v in scope.get("headers", []) if k == b"authorization"), b"").decode("latin-1")
            if not self.auth.bearer_known(auth):
                client = scope.get("client")
                try:  # a token not verified yet costs an scrypt: off the event loop
                    ok = await anyio.to_thread.run_sync(self.auth.bearer, auth, client[0] if client else "unknown")
                except RateLimited as err:
                    return await _send_json(send, 429, err.detail, [(b"retry-after", str(err.retry_after).encode())])
                if not ok:
                    return await _send_json(send, 401, "admin token required: send 'Authorization: Bearer <token>'",
                                            [(b"www-authenticate", b"Bearer")])
        limit = self.upload_limit if upload else self.json_limit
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
        deadline = asyncio.get_running_loop().time() + self.body_timeout
        body_done = False

        async def limited_receive():
            nonlocal received, refused, body_done
            if body_done:  # e.g. a response listening for the client's disconnect
                return await receive()
            try:  # a body trickled in slowly would hold a request slot: it has a deadline too
                async with asyncio.timeout_at(deadline):
                    message = await receive()
            except TimeoutError:
                if not started and not refused:
                    refused = True
                    log.warning("closed an idle connection: request body not received within %.0f s", self.body_timeout)
                    await _send_json(send, 408, f"the request body did not arrive within {self.body_timeout:.0f} s")
                raise BodyTooLarge() from None
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                body_done = not message.get("more_body", False)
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


async def _send_json(send, status: int, detail: str, headers=()) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *headers]})
    await send({"type": "http.response.body", "body": body})


class ConcurrencyLimit:
    """At most `limit` requests in progress in this worker; one beyond is answered 503 + Retry-After at once.

    Unlike uvicorn's --limit-concurrency, which also counts open connections, idle
    connections do not count here, so an attacker holding connections open cannot make
    the requests of real clients fail (idle connections have their own limits: see
    server/core/protocol.py).
    """

    def __init__(self, app, limit: int, per_client: FileBuckets | Buckets | None = None, auth: AdminAuth | None = None,
                 refused: dict | None = None, refusal_delay: float = 0.0, max_delayed: int = 1024):
        self.app = app
        self.limit = max(1, int(limit))
        self.active = 0
        self.auth = auth
        # POST path -> what a client its quotas have refused gets again until it may retry, before routing or a
        # thread (e.g. routers.episodes.KnownRefusals), so a flood of refused requests costs little:
        # async (client address, receive) -> (RateLimited or None, the receive the app reads the body from)
        self.refused = refused or {}
        # requests per client address (server.core.shared_buckets, shared by the workers); None: no limit
        self.buckets = per_client
        # a client refused by either waits for its 429 as long as its Retry-After, up to `refusal_delay` s: a
        # flood that ignores Retry-After waits on each answer before its connection sends again, so it sends
        # about one request a second per connection instead of as many as the server can refuse (a waiting
        # refusal is an idle coroutine). At most `max_delayed` wait at once; beyond, they are answered at once
        self.refusal_delay = float(refusal_delay)
        self.max_delayed = int(max_delayed)
        self.delayed = 0

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        if self.buckets is not None:
            client = scope.get("client")
            wait = self.buckets.take(client[0] if client else "unknown")
            if wait is not None:
                auth = next((v for k, v in scope.get("headers", []) if k == b"authorization"), b"")
                if not (self.auth and self.auth.bearer_known(auth.decode("latin-1"))):
                    log.warning("Exceeded the request rate of a client")
                    return await self._refuse(send, "too many requests from this client; slow down",
                                              max(1, math.ceil(wait)))
        known = self.refused.get(scope["path"]) if scope.get("method") == "POST" else None
        if known is not None and not any(k == b"authorization" for k, _ in scope.get("headers", [])):
            client = scope.get("client")
            refusal, receive = await known(client[0] if client else "unknown", receive)
            if refusal is not None:
                return await self._refuse(send, refusal.detail, refusal.retry_after)
        if self.active >= self.limit:
            log.warning("Exceeded concurrency limit: %d requests in progress", self.active)
            return await _send_json(send, 503, f"the server is busy ({self.active} requests in progress); retry",
                                    [(b"retry-after", b"1")])
        self.active += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.active -= 1

    async def _refuse(self, send, detail: str, retry_after: int) -> None:
        if self.refusal_delay > 0 and self.delayed < self.max_delayed:
            self.delayed += 1
            try:
                await asyncio.sleep(min(self.refusal_delay, retry_after))
            finally:
                self.delayed -= 1
        await _send_json(send, 429, detail, [(b"retry-after", str(retry_after).encode())])


def _validation_message(errors) -> str:
    parts = []
    for e in errors[:5]:
        loc = ".".join(str(x) for x in e.get("loc", ()) if x != "body") or "body"
        parts.append(f"{loc}: {e.get('msg', 'invalid')}")
    return "invalid request: " + "; ".join(parts)


@dataclass(frozen=True)
class AdminToken:
    """The admin token as this process knows it: always its hash, the token itself only when it
    came from the settings or was generated just now (it is never stored)."""

    stored_hash: str  # admin_auth.hash_token's salted scrypt string ("" for a token from the settings)
    token: str | None
    generated: bool
    origin: str  # "settings" | "generated" | "database"


TOKEN_HASH_KEY = "admin_token_scrypt"  # migration 0005 wrapped the older unsalted admin_token_sha256


def token_file(settings: Settings) -> Path:
    return settings.resolved_data_dir() / "admin-token"


def admin_token(db: Database, settings: Settings) -> AdminToken:
    """From settings, else the hash stored in the database, else a new token (stored as its hash only).

    A database from before hashing keeps the token in plaintext: it is replaced by its hash here.
    A generated token is written once to `<data dir>/admin-token`, readable by its owner only.
    """
    if settings.admin_token:
        # known as it is: nothing to hash or store (AdminAuth compares it under a key of its own)
        return AdminToken("", settings.admin_token.strip(), False, "settings")
    with db.session() as session:
        plain = session.get(models.ServerConfig, "admin_token")
        if plain is not None:  # an older database: keep only the hash from now on
            with contextlib.suppress(IntegrityError), db.writing():
                if session.get(models.ServerConfig, TOKEN_HASH_KEY) is None:
                    session.add(models.ServerConfig(key=TOKEN_HASH_KEY, value=hash_token(plain.value)))
                session.delete(plain)
                session.commit()
            session.rollback()
            log.warning("the admin token was stored in plaintext; only its hash is kept now")
        row = session.get(models.ServerConfig, TOKEN_HASH_KEY)
        if row is not None:
            return AdminToken(row.value, None, False, "database")
        token = secrets.token_urlsafe(24)
        stored = hash_token(token)
        try:
            with db.transaction(session):
                session.add(models.ServerConfig(key=TOKEN_HASH_KEY, value=stored))
        except IntegrityError:  # another worker generated it first
            session.rollback()
            return AdminToken(session.get(models.ServerConfig, TOKEN_HASH_KEY).value, None, False, "database")
    with contextlib.suppress(OSError):
        write_private(token_file(settings), token + "\n")
    return AdminToken(stored, token, True, "generated")


def reset_admin_token(db: Database, settings: Settings) -> str:
    """A new admin token (the old one stops working, and every admin login ends); only its hash is stored."""
    token = secrets.token_urlsafe(24)
    with db.session() as session, db.writing():
        session.merge(models.ServerConfig(key=TOKEN_HASH_KEY, value=hash_token(token)))
        old = session.get(models.ServerConfig, "admin_token")
        if old is not None:
            session.delete(old)
        session.commit()
    revoke_all_sessions(db)
    with contextlib.suppress(OSError):
        write_private(token_file(settings), token + "\n")
    return token


def announce_token(admin: AdminToken, settings: Settings) -> str:
    """The line `vsearch serve` prints about the admin token; the token itself only when just generated."""
    if admin.generated:
        return (f"vsearch: generated admin token {admin.token} (shown once; only its hash is stored; "
                f"also in {token_file(settings)}, readable by you only)")
    if admin.origin == "settings":
        return "vsearch: admin token set by VSEARCH_ADMIN_TOKEN"
    return ("vsearch: admin token stored as a hash in the database (generated on the first start; "
            f"see {token_file(settings)}, or run `vsearch admin-token --reset`)")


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


def init_database(settings: Settings) -> tuple[Database, AdminToken]:
    private_sqlite_file(settings.database_url)
    db = Database(settings.database_url, sqlite_synchronous=settings.sqlite_synchronous, background_checkpoints=True)
    db.hold()  # `vsearch db upgrade` refuses a database a server holds; waits here while one runs
    try:
        db.upgrade()  # raises migrate.DatabaseTooNew before touching a newer database
    except BaseException:
        db.dispose()  # lets go of the database (and its lock) at once
        raise
    admin = admin_token(db, settings)
    if settings.create_demo:
        ensure_demo_study(db)
    return db, admin


def create_app(settings: Settings | None = None) -> FastAPI:
    """The FastAPI app over `settings.database_url` (tables and the demo study are created here)."""
    settings = settings or Settings()
    logs.install()
    db, secret = init_database(settings)
    data_dir = private_dir(settings.resolved_data_dir())
    tighten(data_dir)
    compute = AgentPool(settings, data_dir)
    jobs = JobRunner(db, data_dir, compute=compute)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        if secret.generated and not app.state.token_announced:
            print(announce_token(secret, settings), file=sys.stderr, flush=True)
        if settings.threads:
            import anyio.to_thread

            anyio.to_thread.current_default_thread_limiter().total_tokens = settings.threads
        if settings.agent_prewarm:
            compute.prewarm()
        db.start_checkpoints()
        jobs.start()
        resumed = jobs.pickup() if settings.jobs_recovered else jobs.recover(settings.resume_jobs)
        if resumed and not settings.jobs_recovered:
            log.warning("%s %d unfinished evaluation job(s) from a previous run",
                        "resuming" if settings.resume_jobs else "marked failed", len(resumed))
        if not settings.jobs_recovered and (lost := recover_plays(db)):
            log.warning("marked failed %d agent play(s) a previous run left playing", lost)
        yield
        for task in list(app.state.background):  # agent plays still going: their rows say playing
            task.cancel()
        compute.shutdown()  # first: a job waiting on an agent process is released at once
        jobs.stop()
        await app.state.commits.close()
        db.dispose()

    # FastAPIOffline serves Swagger UI's and ReDoc's assets from the package, not a CDN, so /docs
    # works on a lab machine without internet
    app = FastAPIOffline(
        title="vsearch",
        version=__version__,
        description="Visual search with RL agents and with people: environments, episodes, evaluations, "
                    "replays and human studies. Contract: docs/API.md.",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.db = db
    app.state.admin = secret
    app.state.admin_token = secret.token  # None unless from the settings or generated by this process
    app.state.admin_token_hash = secret.stored_hash
    app.state.admin_auth = AdminAuth(db, secret.stored_hash, secret.token, settings)
    app.state.admin_token_generated = secret.generated
    app.state.token_announced = False  # `vsearch serve` prints the token itself
    tune_allocator()  # memory freed by evicted engines goes back to the system (server.core.live)
    app.state.lives = LiveEpisodes(settings.live_episodes, settings.live_bytes, settings.live_participant_share,
                                   settings.live_active_s)
    app.state.commits = StepCommits(db)  # the step endpoints' group commit (server.core.commits)
    app.state.caches = Caches.from_settings(settings)
    app.state.background = set()  # agent plays answered 202, until their episode is stored
    app.state.jobs = jobs
    app.state.compute = compute
    # per-address quotas counted in the database, so they hold as configured with any number of workers
    app.state.episode_buckets = SharedBuckets(db, "episodes", settings.episodes_per_minute)
    app.state.join_buckets = SharedBuckets(db, "joins", settings.joins_per_client_per_minute)
    app.state.big_episode_bytes = SharedBuckets(db, "big-episode-bytes", settings.big_episode_bytes_per_minute)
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

    @app.exception_handler(DomainError)
    async def _domain(request: Request, exc: DomainError):
        return JSONResponse({"detail": exc.detail}, status_code=exc.status)

    @app.exception_handler(Refused)
    async def _refused(request: Request, exc: Refused):
        headers = {"Retry-After": str(exc.retry_after)} if exc.retry_after else None
        return JSONResponse({"detail": exc.detail}, status_code=exc.status, headers=headers)

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return JSONResponse({"detail": "internal server error (a bug: please report it)"}, status_code=500)

    @app.get("/api/health", response_model=Health, tags=["meta"])
    def health() -> Health:
        return Health(status="ok", version=__version__)

    from server.api.routers import (
        admin,
        admin_pages,
        envs,
        episodes,
        evaluations,
        pages,
        policies,
        replays,
        results,
        session,
        studies,
    )

    # the key-press routers first: a request is matched against the routers in this order, and each
    # router passed costs its own route scan (measured: 11 % of a step's CPU when session came last)
    for module in (session, episodes, envs, policies, evaluations, replays, results, studies, admin):
        app.include_router(module.router, prefix="/api")
    app.include_router(pages.router)
    app.include_router(admin_pages.router)  # /admin: HTML pages behind the login cookie
    # the key presses skip FastAPI's routing (server.api.hotpath); added first, so inside the limits below
    app.add_middleware(DirectRoutes, routes=[("POST", "/api/episodes/{episode_id}/steps", episodes.step_episode),
                                             ("POST", "/api/session/steps", session.step_direct)])
    app.add_middleware(BodyLimit, json_limit=settings.json_body_limit, upload_limit=settings.upload_limit,
                       auth=app.state.admin_auth, body_timeout=settings.body_timeout)
    # a sustained `requests_per_second` per address, in bursts of twice that, however many workers serve
    request_rate = (shared_buckets(bucket_file(data_dir), int(2 * settings.requests_per_second), period=2.0)
                    if settings.requests_per_second > 0 else None)
    app.add_middleware(ConcurrencyLimit, limit=settings.max_requests, per_client=request_rate,
                       auth=app.state.admin_auth, refusal_delay=settings.refusal_delay_s,
                       refused={"/api/episodes": episodes.KnownRefusals(app.state.episode_buckets, app.state.big_episode_bytes,
                                                                        settings)})  # refuses before anything else runs
    app.add_middleware(SecurityHeaders)  # outermost: its headers go on the refusals too
    return app
