"""`vsearch serve` and `vsearch study create|export|list`, registered through the core CLI's entry points."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_DB = "sqlite:///./vsearch.db"


def _settings(db: str | None):
    from .settings import Settings

    return Settings(database_url=db) if db else Settings()


def _check_url(url: str) -> None:
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    from vsearch_core.cli import CliError

    try:
        make_url(url)
    except ArgumentError as err:
        raise CliError(f"--db is not a database URL ({err}); for example sqlite:///./vsearch.db") from None


def _open_db(args: argparse.Namespace):
    """(settings, database) for a study command; creates the tables on a new database."""
    from .main import init_database

    settings = _settings(args.db)
    _check_url(settings.database_url)
    db, _ = init_database(settings)
    return settings, db


def _raise_fd_limit() -> int:
    """Raise the soft limit on open files to the hard one (idle connections cost one each)."""
    try:
        import resource

        soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
        if hard == resource.RLIM_INFINITY or hard > soft:
            target = hard if hard != resource.RLIM_INFINITY else max(soft, 65536)
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            return target
        return soft
    except (ImportError, ValueError, OSError):
        return -1


def cmd_serve(args: argparse.Namespace) -> int:
    import os

    import uvicorn

    from vsearch_core.cli import CliError

    from .jobs import JobRunner
    from .main import announce_token, create_app, init_database

    if not 1 <= args.workers <= 64:
        raise CliError("--workers must be between 1 and 64")
    if min(args.limit_concurrency, args.keep_alive, args.max_pending) < 1 or args.header_timeout <= 0:
        raise CliError("--limit-concurrency, --keep-alive, --max-pending and --header-timeout must be positive")
    os.environ["VSEARCH_MAX_REQUESTS"] = str(args.limit_concurrency)  # for the app, in every worker
    os.environ.setdefault("VSEARCH_AGENT_PREWARM", "true")  # agent processes ready before the first request
    settings = _settings(args.db)
    _check_url(settings.database_url)
    files = _raise_fd_limit()
    # read by server.protocol in each worker process (spawned workers import it afresh)
    os.environ["VSEARCH_HEADER_TIMEOUT"] = str(args.header_timeout)
    os.environ["VSEARCH_MAX_PENDING"] = str(args.max_pending)
    from .protocol import HeaderDeadlineH11Protocol

    HeaderDeadlineH11Protocol.header_timeout = args.header_timeout
    HeaderDeadlineH11Protocol.max_pending = args.max_pending
    serve = dict(host=args.host, port=args.port, log_level=args.log_level, access_log=args.access_log,
                 timeout_keep_alive=args.keep_alive, backlog=args.backlog, h11_max_incomplete_event_size=args.max_header_bytes,
                 http=HeaderDeadlineH11Protocol, timeout_graceful_shutdown=10)
    if args.workers == 1:
        app = create_app(settings)
        admin = app.state.admin
        app.state.token_announced = True
    else:
        # the state lives in the database, so worker processes share it; the parent sets it up once
        db, admin = init_database(settings)
        JobRunner(db, settings.resolved_data_dir()).recover(settings.resume_jobs, submit=False)
        db.dispose()
        os.environ.update(VSEARCH_DATABASE_URL=settings.database_url, VSEARCH_JOBS_RECOVERED="true",
                          VSEARCH_CREATE_DEMO="false")
    print(f"vsearch: serving http://{args.host}:{args.port}/ on {settings.database_url}"
          + (f" with {args.workers} worker processes" if args.workers > 1 else ""), file=sys.stderr)
    print(f"vsearch: at most {args.limit_concurrency} requests at once per worker (503 beyond), "
          f"{args.max_pending} connections without a request yet, idle connections closed after {args.keep_alive} s, "
          f"request heads due within {args.header_timeout:g} s"
          + (f", {files} open files" if files > 0 else ""), file=sys.stderr)
    print(announce_token(admin, settings), file=sys.stderr, flush=True)
    if args.workers == 1:
        uvicorn.run(app, **serve)
    else:
        uvicorn.run("server.main:create_app", factory=True, workers=args.workers, **serve)
    return 0


def cmd_admin_token(args: argparse.Namespace) -> int:
    from .main import reset_admin_token, token_file

    settings, db = _open_db(args)
    if settings.admin_token:
        print("the admin token is set by VSEARCH_ADMIN_TOKEN; change it there", file=sys.stderr)
        return 1
    if not args.reset:
        print("only a hash of the admin token is stored, so it cannot be shown again; "
              f"it was written to {token_file(settings)} when generated. "
              "`vsearch admin-token --reset` makes a new one.", file=sys.stderr)
        return 0
    token = reset_admin_token(db, settings)
    print(token)
    print(f"vsearch: new admin token (the old one no longer works; also in {token_file(settings)}); "
          "restart running servers to use it", file=sys.stderr)
    return 0


def cmd_study_create(args: argparse.Namespace) -> int:
    from studies.protocol import load_protocol
    from vsearch_core.cli import CliError

    from .study_store import StudyExists, create_study

    protocol, text = load_protocol(args.file)
    settings, db = _open_db(args)
    with db.session() as session:
        try:
            create_study(db, session, text)
        except StudyExists:
            raise CliError(f"a study with slug {protocol.slug!r} already exists in {settings.database_url}") from None
    print(f"created study {protocol.slug!r}: {len(protocol.practice_levels)} practice, {len(protocol.trial_levels)} trials; "
          f"play it at /play/{protocol.slug}?pid=<participant id>")
    return 0


def cmd_study_list(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from . import models
    from .study_store import study_counts

    _, db = _open_db(args)
    with db.session() as session:
        print(f"{'slug':<24}{'participants':>14}{'trials done':>13}{'completed':>11}")
        for study in session.scalars(select(models.Study).order_by(models.Study.slug)):
            c = study_counts(session, study)
            print(f"{study.slug:<24}{c['participants']:>14}{c['trials_done']:>13}{c['completed']:>11}")
    return 0


def cmd_study_export(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from studies.export import to_json, write_export
    from vsearch_core.cli import CliError

    from . import models
    from .study_store import export_tables

    settings, db = _open_db(args)
    with db.session() as session:
        study = session.scalar(select(models.Study).where(models.Study.slug == args.slug))
        if study is None:
            raise CliError(f"no study {args.slug!r} in {settings.database_url}")
        tables = export_tables(session, study)
    if args.out is None and args.format == "json":
        print(to_json(tables, study=args.slug))
        return 0
    for path in write_export(Path(args.out or "."), args.slug, tables, args.format):
        print(path)
    return 0


def _protocol_errors(func):
    """Report a bad protocol file as a one-line CLI error."""

    def run(args: argparse.Namespace) -> int:
        from studies.protocol import ProtocolError
        from vsearch_core.cli import CliError

        try:
            return func(args)
        except ProtocolError as err:
            raise CliError(str(err)) from None

    return run


def register(subparsers) -> None:
    p = subparsers.add_parser("serve", help="serve the web app and REST API (uvicorn)")
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on")
    p.add_argument("--port", type=int, default=8000, help="TCP port")
    p.add_argument("--db", default=None, help=f"SQLAlchemy database URL (default $VSEARCH_DATABASE_URL or {DEFAULT_DB})")
    p.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    p.add_argument("--workers", type=int, default=1,
                   help="worker processes (a player's connection stays with one worker, whose engines stay warm)")
    p.add_argument("--keep-alive", type=int, default=5, help="seconds an idle HTTP connection is kept open after a response")
    p.add_argument("--header-timeout", type=float, default=10.0,
                   help="seconds a connection has to send a complete request head (slow or idle ones are closed)")
    p.add_argument("--max-pending", type=int, default=4096,
                   help="connections per worker that have not sent a request yet; beyond, the oldest is closed")
    p.add_argument("--limit-concurrency", type=int, default=512,
                   help="requests in progress per worker beyond which new ones get 503 (idle connections do not count)")
    p.add_argument("--backlog", type=int, default=1024, help="pending TCP connections the kernel queues")
    p.add_argument("--max-header-bytes", type=int, default=16 * 1024,
                   help="largest request head accepted (h11's incomplete-event limit)")
    p.add_argument("--no-access-log", dest="access_log", action="store_false", help="do not log every request")
    p.set_defaults(func=cmd_serve)

    t = subparsers.add_parser("admin-token", help="reset the server's admin token (only its hash is stored)")
    t.add_argument("--reset", action="store_true", help="generate a new token, print it once and store its hash")
    t.add_argument("--db", default=None, help="SQLAlchemy database URL")
    t.set_defaults(func=cmd_admin_token)

    study = subparsers.add_parser("study", help="create, list and export human-baseline studies")
    sub = study.add_subparsers(dest="study_command", required=True, metavar="ACTION")
    c = sub.add_parser("create", help="create a study from a protocol TOML file")
    c.add_argument("file", help="protocol file, e.g. studies/protocols/gaussian-baseline.toml")
    c.add_argument("--db", default=None, help="SQLAlchemy database URL")
    c.set_defaults(func=_protocol_errors(cmd_study_create))
    ls = sub.add_parser("list", help="list studies with their progress")
    ls.add_argument("--db", default=None, help="SQLAlchemy database URL")
    ls.set_defaults(func=cmd_study_list)
    e = sub.add_parser("export", help="export a study's participants, episodes, steps and events")
    e.add_argument("slug", help="the study's slug")
    e.add_argument("--format", choices=["csv", "json"], default="json")
    e.add_argument("--out", default=None, help="folder for the files (JSON goes to stdout without it)")
    e.add_argument("--db", default=None, help="SQLAlchemy database URL")
    e.set_defaults(func=cmd_study_export)
