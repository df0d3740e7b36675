"""Alembic environment for the vsearch server, driven from `server.core.migrate` (no alembic.ini).

`server.core.migrate` passes an open connection in `config.attributes["connection"]`; run through
the `alembic` command line instead, the URL comes from the config's `sqlalchemy.url` or
$VSEARCH_DATABASE_URL.
"""

from __future__ import annotations

import os

from alembic import context
from sqlalchemy import create_engine

from server.core.models import Base
from vsearch_core.cli import DEFAULT_DB_URL

config = context.config
target_metadata = Base.metadata


def _configure(connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=connection.dialect.name == "sqlite",  # SQLite alters tables by copying them
        compare_server_default=True,
    )


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _configure(connection)
        with context.begin_transaction():
            context.run_migrations()
        return
    url = config.get_main_option("sqlalchemy.url") or os.environ.get("VSEARCH_DATABASE_URL", DEFAULT_DB_URL)
    engine = create_engine(url)
    with engine.connect() as connection:
        _configure(connection)
        with context.begin_transaction():
            context.run_migrations()
    engine.dispose()


if context.is_offline_mode():
    raise SystemExit("vsearch migrations run online only (vsearch db upgrade)")
run_migrations_online()
