"""Admin login sessions, and the admin token kept under a salted slow hash.

A login now makes a random session id; `admin_sessions` keeps its SHA-256 and its times, so
nothing in the database is enough to make a valid cookie (the old cookie was derived from the
stored token hash, and never ended).

The admin token was kept as its unsalted SHA-256 (`admin_token_sha256`), or, in databases from
before hashing, in plaintext (`admin_token`). The server now hashes the token's SHA-256 with
scrypt and a random salt, so this upgrade wraps the old hash in place: the same token keeps
working, and no unsalted hash is left. The downgrade cannot unwrap it: it drops the row, and the
older server then generates (and prints) a new token on its next start.

Revision ID: 0005_admin_sessions
Revises: 0004_agent_plays
"""

from __future__ import annotations

import base64
import hashlib
import secrets

import sqlalchemy as sa
from alembic import op

revision = "0005_admin_sessions"
down_revision = "0004_agent_plays"
branch_labels = None
depends_on = None

N, R, P = 2**14, 8, 1  # the server's parameters when this was written (server/core/admin_auth.py)


def _b64(raw: bytes) -> str:
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def _wrapped(digest: bytes) -> str:
    salt = secrets.token_bytes(16)
    key = hashlib.scrypt(digest, salt=salt, n=N, r=R, p=P, maxmem=256 * R * N, dklen=32)
    return f"scrypt${N}${R}${P}${_b64(salt)}${_b64(key)}"


def upgrade() -> None:
    op.create_table(
        "admin_sessions",
        sa.Column("key", sa.String(length=64), nullable=False),
        sa.Column("created", sa.Float(), nullable=False),
        sa.Column("seen", sa.Float(), nullable=False),
        sa.Column("client", sa.String(length=64), nullable=True),
        sa.PrimaryKeyConstraint("key"),
    )
    op.create_index("ix_admin_sessions_seen", "admin_sessions", ["seen"])

    config = sa.table("server_config", sa.column("key", sa.String), sa.column("value", sa.Text))
    conn = op.get_bind()
    old = dict(conn.execute(sa.select(config.c.key, config.c.value).where(
        config.c.key.in_(["admin_token_sha256", "admin_token"]))).all())
    digest = None
    if old.get("admin_token_sha256"):
        try:
            digest = bytes.fromhex(old["admin_token_sha256"])
        except ValueError:
            digest = None  # not a hash this server wrote: dropped, and a new token is generated
    elif old.get("admin_token"):
        digest = hashlib.sha256(old["admin_token"].strip().encode()).digest()
    if old:
        conn.execute(sa.delete(config).where(config.c.key.in_(list(old))))
    if digest is not None:
        conn.execute(sa.insert(config).values(key="admin_token_scrypt", value=_wrapped(digest)))


def downgrade() -> None:
    config = sa.table("server_config", sa.column("key", sa.String))
    op.get_bind().execute(sa.delete(config).where(config.c.key == "admin_token_scrypt"))
    op.drop_index("ix_admin_sessions_seen", table_name="admin_sessions")
    op.drop_table("admin_sessions")
