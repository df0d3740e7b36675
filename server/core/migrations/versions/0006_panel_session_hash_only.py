"""Prolific's SESSION_ID is kept only as a hash.

The session id proves a return visit (with the pid it resumes the participant), yet it was
also kept in plain in `participants.panel_session_id` and exported. The upgrade hashes any
plain value whose row has no hash yet into `panel_session` (so resuming still works),
overwrites the plain values, and drops the column. On SQLite, secure_delete zeroes the freed
bytes, so the old values do not linger in the file's free space. The downgrade adds the
column back empty: the plain values are gone for good.

Revision ID: 0006_panel_session_hash_only
Revises: 0005_admin_sessions
"""

from __future__ import annotations

import hashlib

import sqlalchemy as sa
from alembic import op

revision = "0006_panel_session_hash_only"
down_revision = "0005_admin_sessions"
branch_labels = None
depends_on = None


def upgrade() -> None:
    conn = op.get_bind()
    sqlite = conn.dialect.name == "sqlite"
    if sqlite:
        conn.exec_driver_sql("PRAGMA secure_delete = ON")
    # the same digest as the join's (server/api/routers/studies.py _digest)
    unhashed = conn.execute(sa.text("SELECT id, panel_session_id FROM participants "
                                    "WHERE panel_session_id IS NOT NULL AND panel_session IS NULL")).all()
    for pid, plain in unhashed:
        conn.execute(sa.text("UPDATE participants SET panel_session = :digest WHERE id = :id"),
                     {"digest": hashlib.sha256(plain.encode()).hexdigest(), "id": pid})
    conn.execute(sa.text("UPDATE participants SET panel_session_id = NULL WHERE panel_session_id IS NOT NULL"))
    # SQLite (3.35+) drops a plain column in place; a batch rebuild would drop a table others reference
    op.drop_column("participants", "panel_session_id")
    if sqlite:
        conn.exec_driver_sql("PRAGMA secure_delete = OFF")


def downgrade() -> None:
    op.add_column("participants", sa.Column("panel_session_id", sa.String(length=128), nullable=True))
