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
    db, _, _ = init_database(settings)
    return settings, db


def cmd_serve(args: argparse.Namespace) -> int:
    import os

    import uvicorn

    from vsearch_core.cli import CliError

    from .jobs import JobRunner
    from .main import create_app, init_database

    if not 1 <= args.workers <= 64:
        raise CliError("--workers must be between 1 and 64")
    settings = _settings(args.db)
    _check_url(settings.database_url)
    serve = dict(host=args.host, port=args.port, log_level=args.log_level, access_log=args.access_log,
                 timeout_keep_alive=args.keep_alive)
    if args.workers == 1:
        app = create_app(settings)
        token, generated = app.state.admin_token, app.state.admin_token_generated
        app.state.token_announced = True
    else:
        # the state lives in the database, so worker processes share it; the parent sets it up once
        db, token, generated = init_database(settings)
        JobRunner(db, settings.resolved_data_dir()).recover(settings.resume_jobs, submit=False)
        db.dispose()
        os.environ.update(VSEARCH_DATABASE_URL=settings.database_url, VSEARCH_JOBS_RECOVERED="true",
                          VSEARCH_CREATE_DEMO="false")
    origin = "set by VSEARCH_ADMIN_TOKEN" if settings.admin_token else ("generated now" if generated else "stored in the database")
    print(f"vsearch: serving http://{args.host}:{args.port}/ on {settings.database_url}"
          + (f" with {args.workers} worker processes" if args.workers > 1 else ""), file=sys.stderr)
    print(f"vsearch: admin token ({origin}): {token}", file=sys.stderr, flush=True)
    if args.workers == 1:
        uvicorn.run(app, **serve)
    else:
        uvicorn.run("server.main:create_app", factory=True, workers=args.workers, **serve)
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
    p.add_argument("--keep-alive", type=int, default=30, help="seconds an idle HTTP connection is kept open")
    p.add_argument("--no-access-log", dest="access_log", action="store_false", help="do not log every request")
    p.set_defaults(func=cmd_serve)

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
