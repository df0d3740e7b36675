"""`vsearch serve` and `vsearch study create|export|list`, registered through the core CLI's entry points."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _settings(db: str | None):
    from server.core.settings import Settings

    return Settings(database_url=db) if db else Settings()


def _check_url(url: str) -> None:
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    from vsearch_core.cli import CliError

    try:
        parsed = make_url(url)
    except ArgumentError as err:
        raise CliError(f"--db is not a database URL ({err}); for example sqlite:///./vsearch.db") from None
    backend = parsed.get_backend_name()
    if backend not in SUPPORTED_BACKENDS:
        raise CliError(f"vsearch stores its data in SQLite or PostgreSQL, not {backend}: use sqlite:///FILE "
                       "or postgresql://USER@HOST/DB")
    try:
        parsed.get_dialect().import_dbapi()
    except ImportError as err:
        extra = " (pip install 'vsearch[postgres]')" if backend == "postgresql" else ""
        raise CliError(f"the database driver for {parsed.drivername} is not installed ({err.name or err}){extra}") from None


SUPPORTED_BACKENDS = ("sqlite", "postgresql")


def _unreachable(settings, err: Exception) -> Exception:
    """A database that cannot be opened, as one line that hides the password."""
    from sqlalchemy.engine import make_url

    from vsearch_core.cli import CliError

    reason = str(getattr(err, "orig", None) or err).strip().splitlines()[0]
    url = make_url(settings.database_url).render_as_string(hide_password=True)
    return CliError(f"cannot open the database {url}: {reason}")


def _check_port(host: str, port: int) -> None:
    """A port out of range, or one another process holds, as one line before anything starts."""
    import socket

    from vsearch_core.cli import CliError

    if not 0 <= port <= 65535:  # 0: the system picks a free one
        raise CliError(f"--port must be between 1 and 65535 (or 0 for any free port), got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as err:
        raise CliError(f"--host {host} is not an address of this machine ({err.strerror})") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(address)
        except OSError as err:
            raise CliError(f"cannot listen on {host}:{port}: {err.strerror} (another server there? "
                           "choose another --port)") from None


def _init_database(settings):
    """main.init_database, with a database newer than this vsearch as a one-line error."""
    from sqlalchemy.exc import OperationalError

    from server.api.main import init_database
    from server.core.migrate import DatabaseTooNew
    from vsearch_core.cli import CliError

    try:
        return init_database(settings)
    except DatabaseTooNew as err:
        raise CliError(str(err)) from None
    except OperationalError as err:
        raise _unreachable(settings, err) from None


def _open_db(args: argparse.Namespace):
    """(settings, database) for a study command; creates or upgrades the tables."""
    settings = _settings(args.db)
    _check_url(settings.database_url)
    db, _ = _init_database(settings)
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
    from server.core.db import release

    held: list[int | None] = []
    try:
        return _serve(args, held)
    finally:
        for fd in held:
            release(fd)


def _serve(args: argparse.Namespace, held: list[int | None]) -> int:
    import functools

    import uvicorn
    from sqlalchemy.exc import OperationalError
    from uvicorn.supervisors import Multiprocess

    from server.api.main import announce_token, create_app
    from server.core.db import hold_database
    from server.core.migrate import DatabaseTooNew
    from server.services.episodes import recover_plays
    from server.services.jobs import JobRunner
    from vsearch_core.cli import CliError

    if not 1 <= args.workers <= 64:
        raise CliError("--workers must be between 1 and 64")
    if min(args.limit_concurrency, args.keep_alive, args.max_pending) < 1 or args.header_timeout <= 0:
        raise CliError("--limit-concurrency, --keep-alive, --max-pending and --header-timeout must be positive")
    settings = _settings(args.db)
    from server.core.admin_auth import short_token_error

    if (short := short_token_error(settings.admin_token)) is not None:
        raise CliError(short)
    update = {"max_requests": args.limit_concurrency}
    if "agent_prewarm" not in settings.model_fields_set:  # agent processes ready before the first request
        update["agent_prewarm"] = True
    settings = settings.model_copy(update=update)
    _check_url(settings.database_url)
    _check_port(args.host, args.port)
    files = _raise_fd_limit()
    from server.core.protocol import HeaderDeadlineH11Protocol, ServeConfig

    serve = dict(host=args.host, port=args.port, log_level=args.log_level, access_log=args.access_log,
                 timeout_keep_alive=args.keep_alive, backlog=args.backlog, h11_max_incomplete_event_size=args.max_header_bytes,
                 http=HeaderDeadlineH11Protocol, timeout_graceful_shutdown=10,
                 header_timeout=args.header_timeout, max_pending=args.max_pending,
                 # a spawned worker answers uvicorn's health ping only once it has imported the app: on a loaded
                 # two-core machine that took longer than uvicorn's 5 s, and the parent killed and restarted it forever
                 timeout_worker_healthcheck=60)
    # held from before the schema is upgraded until the last worker is gone (each worker holds it too),
    # so `vsearch db upgrade` never finds a gap between the parent's set-up and the workers' start
    held.append(hold_database(settings.database_url))
    if args.workers == 1:
        try:
            app = create_app(settings)  # upgrades the schema first
        except DatabaseTooNew as err:
            raise CliError(str(err)) from None
        except OperationalError as err:
            raise _unreachable(settings, err) from None
        admin = app.state.admin
        app.state.token_announced = True
    else:
        # the state lives in the database, so worker processes share it; the parent sets it up once
        db, admin = _init_database(settings)  # upgrades the schema before any worker starts
        JobRunner(db, settings.resolved_data_dir()).recover(settings.resume_jobs, submit=False)
        recover_plays(db)
        db.dispose()
        # each worker builds its app from these settings (uvicorn pickles the Config into it)
        settings = settings.model_copy(update={"jobs_recovered": True, "create_demo": False})
    print(f"vsearch: serving http://{args.host}:{args.port}/ on {settings.database_url}"
          + (f" with {args.workers} worker processes" if args.workers > 1 else ""), file=sys.stderr)
    print(f"vsearch: at most {args.limit_concurrency} requests at once per worker (503 beyond), "
          f"{args.max_pending} connections without a request yet, idle connections closed after {args.keep_alive} s, "
          f"request heads due within {args.header_timeout:g} s"
          + (f", {files} open files" if files > 0 else ""), file=sys.stderr)
    print(announce_token(admin, settings), file=sys.stderr, flush=True)
    try:
        if args.workers == 1:
            server = uvicorn.Server(ServeConfig(app, **serve))
            server.run()
            if not server.started:
                raise CliError("the server stopped before it could listen; see the log above")
        else:
            config = ServeConfig(functools.partial(create_app, settings), factory=True, workers=args.workers, **serve)
            Multiprocess(config, sockets=[config.bind_socket()]).run()
    except KeyboardInterrupt:
        pass
    return 0


def cmd_admin_token(args: argparse.Namespace) -> int:
    from server.api.main import reset_admin_token, token_file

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


def _study_database(args: argparse.Namespace):
    """The settings a study command uses, resolved as `vsearch serve` does; says which on stderr."""
    import os

    from sqlalchemy.engine import make_url

    settings = _settings(args.db)
    _check_url(settings.database_url)
    if args.db:
        source = "from --db"
    elif any(k.upper() == "VSEARCH_DATABASE_URL" for k in os.environ):  # pydantic-settings ignores case
        source = "from VSEARCH_DATABASE_URL"
    else:
        source = "default; set VSEARCH_DATABASE_URL or --db to use the server's"
    shown = make_url(settings.database_url).render_as_string(hide_password=True)
    print(f"database: {shown} ({source})", file=sys.stderr)
    return settings, shown


def _open_existing_db(args: argparse.Namespace):
    """(database, its URL as shown) for a reading command: opened read-only, so it never creates,
    migrates or writes the file, and is safe beside a running server.

    A schema behind this vsearch's is an error that says how to upgrade it.
    """
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import DBAPIError

    from server.core import migrate
    from server.core.db import Database
    from vsearch_core.cli import CliError

    settings, shown = _study_database(args)
    parsed = make_url(settings.database_url)
    if parsed.get_backend_name() == "sqlite":
        if not parsed.database or parsed.database == ":memory:":
            raise CliError("an in-memory SQLite database has no studies; give --db sqlite:///FILE")
        if not Path(parsed.database).is_file():
            raise CliError(f"no database file {parsed.database} ({shown}); give the server's with --db or "
                           "VSEARCH_DATABASE_URL")
    db = Database(settings.database_url, read_only=True)
    try:
        revision, has_tables = migrate.state(db.engine)
        if not has_tables:
            raise CliError(f"{shown} has no vsearch tables (no server has used it)")
        migrate.check_not_newer(db.engine, shown)
        if revision != migrate.head():
            raise CliError(f"{shown} is at schema revision {revision or 'none (from before migrations)'}, older than "
                           f"this vsearch's {migrate.head()}: start `vsearch serve` on it once (it upgrades the schema), "
                           "or run `vsearch db upgrade` while no server runs")
    except migrate.DatabaseTooNew as err:
        db.dispose()
        raise CliError(str(err)) from None
    except DBAPIError as err:  # no server to connect to, or a file that is not a database
        db.dispose()
        raise CliError(f"cannot read {shown}: {' '.join(str(err.orig).split())}") from None
    except CliError:
        db.dispose()
        raise
    return db, shown


def cmd_study_create(args: argparse.Namespace) -> int:
    from server.services.study_store import StudyExists, create_study
    from studies.protocol import load_protocol
    from vsearch_core.cli import CliError

    protocol, text = load_protocol(args.file)
    settings, shown = _study_database(args)
    db, _ = _init_database(settings)
    try:
        with db.session() as session:
            try:
                create_study(db, session, text)
            except StudyExists:
                raise CliError(f"a study with slug {protocol.slug!r} already exists in {shown}") from None
    finally:
        db.dispose()
    # n_trials: a `count` of private trials is drawn by create_study, after the protocol was read
    print(f"created study {protocol.slug!r}: {len(protocol.practice_levels)} practice, {protocol.n_trials} trials; "
          f"play it at /play/{protocol.slug}?pid=<participant id>")
    return 0


def cmd_study_list(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from server.core import models
    from server.services.study_store import study_counts

    db, shown = _open_existing_db(args)
    try:
        with db.session() as session:
            studies = list(session.scalars(select(models.Study).order_by(models.Study.slug)))
            print(f"{'slug':<24}{'participants':>14}{'trials done':>13}{'completed':>11}")
            for study in studies:
                c = study_counts(session, study)
                print(f"{study.slug:<24}{c['participants']:>14}{c['trials_done']:>13}{c['completed']:>11}")
    finally:
        db.dispose()
    if not studies:
        print(f"no studies in {shown}", file=sys.stderr)
    return 0


def cmd_study_export(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from server.core import models
    from server.services.study_store import export_tables, protocol_of
    from studies.export import design_markdown, export_view, to_json, write_export
    from vsearch_core.cli import CliError

    db, shown = _open_existing_db(args)
    try:
        with db.session() as session:
            study = session.scalar(select(models.Study).where(models.Study.slug == args.slug))
            if study is None:
                slugs = list(session.scalars(select(models.Study.slug).order_by(models.Study.slug)))
                has = f"it has {', '.join(slugs)}" if slugs else "it has no studies"
                raise CliError(f"no study {args.slug!r} in {shown}; {has}")
            protocol = protocol_of(study)
            questions = {q.id: q.text for q in protocol.questionnaire}
            tables = export_tables(session, study)
    finally:
        db.dispose()
    if not tables["participants"]:
        print(f"warning: study {args.slug!r} has no participants yet in {shown}", file=sys.stderr)
    fmt = args.format or ("csv" if args.out else "json")
    if args.out is None and fmt == "json":
        print(to_json(export_view(tables, list(questions)), study=args.slug))
        return 0
    for path in write_export(Path(args.out or "."), args.slug, tables, fmt, questionnaire=questions,
                             design=design_markdown(protocol)):
        print(path)
    return 0


def _db_url(args: argparse.Namespace, *, must_exist: bool) -> str:
    from sqlalchemy.engine import make_url

    from vsearch_core.cli import CliError

    url = _settings(args.db).database_url
    _check_url(url)
    parsed = make_url(url)
    if must_exist and parsed.get_backend_name() == "sqlite":
        if not parsed.database or parsed.database == ":memory:":
            raise CliError("an in-memory SQLite database has nothing to read; give --db sqlite:///FILE")
        if not Path(parsed.database).is_file():
            raise CliError(f"no database file {parsed.database}")
    return url


def cmd_db_upgrade(args: argparse.Namespace) -> int:
    from server.api.main import private_sqlite_file
    from server.core.db import Database, DatabaseInUse, claim_database, release
    from server.core.migrate import DatabaseTooNew
    from vsearch_core.cli import CliError

    url = _db_url(args, must_exist=False)
    private_sqlite_file(url)
    try:  # never under a running server: it would go on with the schema it started with
        claim = claim_database(url)
    except DatabaseInUse as err:
        raise CliError(str(err)) from None
    db = Database(url)
    try:
        before, after = db.upgrade()
    except DatabaseTooNew as err:
        raise CliError(str(err)) from None
    finally:
        db.dispose()
        release(claim)
    if before == after:
        print(f"{url}: already at {after} (head)")
    else:
        print(f"{url}: upgraded from {before or 'no revision'} to {after} (head)")
    return 0


def cmd_db_current(args: argparse.Namespace) -> int:
    from server.core import migrate
    from server.core.db import Database

    url = _db_url(args, must_exist=True)
    db = Database(url, read_only=True)
    try:
        revision, tables = migrate.state(db.engine)
    finally:
        db.dispose()
    head = migrate.head()
    if revision is None:
        print("no revision: written before migrations (`vsearch db upgrade` or `vsearch serve` stamps and upgrades it)"
              if tables else "no revision: an empty database")
    elif revision == head:
        print(f"{revision} (head)")
    elif revision in {r for r, _, _ in migrate.history()}:
        print(f"{revision} (behind head {head}; `vsearch db upgrade`)")
    else:
        print(f"{revision} (unknown here: written by a newer vsearch, whose schema this one's head {head} predates)")
    return 0


def cmd_db_history(args: argparse.Namespace) -> int:
    from server.core import migrate

    head = migrate.head()
    for revision, down, message in migrate.history():
        print(f"{down or '<base>'} -> {revision}{' (head)' if revision == head else ''}: {message}")
    return 0


def cmd_db_revision(args: argparse.Namespace) -> int:
    from server.core import migrate

    path = migrate.new_revision(args.message)
    print(f"{path}: read it, edit what autogenerate cannot know (renames, data), and add a test")
    return 0


def cmd_db_backup(args: argparse.Namespace) -> int:
    import os
    import shutil
    import sqlite3
    import subprocess

    from sqlalchemy.engine import make_url

    from vsearch_core.cli import CliError

    url = _db_url(args, must_exist=True)
    parsed = make_url(url)
    out = Path(args.file)
    if out.exists():
        raise CliError(f"{out} exists; give a new file name")
    if parsed.get_backend_name() == "sqlite":
        from server.core.db import read_only_uri

        # SQLite's online backup: a consistent snapshot while servers keep writing. The source is opened
        # read-only, so that closing it can never checkpoint or delete the WAL of a running server
        source = sqlite3.connect(read_only_uri(parsed.database), uri=True, timeout=30)
        target = sqlite3.connect(out)
        try:
            source.backup(target)  # in one step: a read snapshot, which in WAL mode never blocks writers
            ok = target.execute("PRAGMA quick_check").fetchone()[0]
        finally:
            target.close()
            source.close()
        if ok != "ok":
            raise CliError(f"the copy {out} failed SQLite's quick_check: {ok}")
        os.chmod(out, 0o600)
        print(f"{out}: a consistent copy of {parsed.database} ({out.stat().st_size} bytes)")
        return 0
    if parsed.get_backend_name() == "postgresql":
        pg_dump = shutil.which("pg_dump")
        if pg_dump is None:
            raise CliError("backing up PostgreSQL needs pg_dump (Debian: apt-get install postgresql-client)")
        env = dict(os.environ)
        if parsed.password:
            env["PGPASSWORD"] = str(parsed.password)
        dsn = parsed.set(drivername="postgresql", password=None).render_as_string(hide_password=False)
        done = subprocess.run([pg_dump, "--format=custom", f"--file={out}", f"--dbname={dsn}"], env=env)
        if done.returncode != 0:
            raise CliError(f"pg_dump exited with status {done.returncode}")
        print(f"{out}: pg_dump of {parsed.render_as_string()} (restore with pg_restore)")
        return 0
    raise CliError(f"backup knows SQLite and PostgreSQL, not {parsed.get_backend_name()}")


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
    from vsearch_core.cli import add_db_option

    p = subparsers.add_parser("serve", help="serve the web app and REST API (uvicorn)")
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on")
    p.add_argument("--port", type=int, default=8000, help="TCP port")
    add_db_option(p)
    p.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"],
                   help="uvicorn's log level")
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
    add_db_option(t)
    t.set_defaults(func=cmd_admin_token)

    database = subparsers.add_parser("db", help="upgrade, inspect and back up the server's database")
    dbsub = database.add_subparsers(dest="db_command", required=True, metavar="ACTION")
    u = dbsub.add_parser("upgrade", help="create or migrate the schema to this vsearch's newest revision")
    add_db_option(u)
    u.set_defaults(func=cmd_db_upgrade)
    cu = dbsub.add_parser("current", help="the database's schema revision")
    add_db_option(cu)
    cu.set_defaults(func=cmd_db_current)
    h = dbsub.add_parser("history", help="the schema revisions this vsearch knows, oldest first")
    h.set_defaults(func=cmd_db_history)
    r = dbsub.add_parser("revision", help="for developers: write the next migration from the models' difference to head")
    r.add_argument("message", help="what changed, e.g. 'participants: browser language'")
    r.set_defaults(func=cmd_db_revision)
    b = dbsub.add_parser("backup", help="an online, consistent copy (SQLite's backup API, or pg_dump for PostgreSQL)")
    b.add_argument("file", help="the new file to write")
    add_db_option(b)
    b.set_defaults(func=cmd_db_backup)

    study = subparsers.add_parser("study", help="create, list and export human-baseline studies")
    sub = study.add_subparsers(dest="study_command", required=True, metavar="ACTION")
    c = sub.add_parser("create", help="create a study from a protocol TOML file")
    c.add_argument("file", help="protocol file, e.g. studies/protocols/gaussian-baseline.toml")
    add_db_option(c)
    c.set_defaults(func=_protocol_errors(cmd_study_create))
    ls = sub.add_parser("list", help="list studies with their progress")
    add_db_option(ls)
    ls.set_defaults(func=cmd_study_list)
    e = sub.add_parser("export", help="export a study's tables (participants, episodes, steps, events, trials) "
                                      "with their codebook")
    e.add_argument("slug", help="the study's slug")
    e.add_argument("--format", choices=["csv", "json"], default=None,
                   help="csv: one file per table; json: one file (default: csv with --out, else JSON to stdout)")
    e.add_argument("--out", default=None, help="folder for the files and the codebook (JSON goes to stdout without it)")
    add_db_option(e)
    e.set_defaults(func=cmd_study_export)
