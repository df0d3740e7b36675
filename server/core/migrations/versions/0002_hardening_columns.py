"""Server hardening: participants' panel session, claimed pid and event count; who queued an evaluation.

Databases between 32e42b9 and the first migration may already hold some of these columns
(the server used to add missing columns itself at start-up), so each is added only where absent.

Revision ID: 0002_hardening_columns
Revises: 0001_baseline
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002_hardening_columns"
down_revision = "0001_baseline"
branch_labels = None
depends_on = None


def _columns(table: str) -> set[str]:
    return {c["name"] for c in sa.inspect(op.get_bind()).get_columns(table)}


def _indexes(table: str) -> set[str]:
    return {i["name"] for i in sa.inspect(op.get_bind()).get_indexes(table)}


def upgrade() -> None:
    have = _columns("participants")
    with op.batch_alter_table("participants") as batch:
        if "panel_session" not in have:
            batch.add_column(sa.Column("panel_session", sa.String(length=64), nullable=True))
        if "claimed_pid" not in have:
            batch.add_column(sa.Column("claimed_pid", sa.String(length=128), nullable=True))
        if "events" not in have:
            batch.add_column(sa.Column("events", sa.Integer(), server_default="0", nullable=False))
    if "client" not in _columns("evaluations"):
        with op.batch_alter_table("evaluations") as batch:
            batch.add_column(sa.Column("client", sa.String(length=64), nullable=True))
    if "ix_evaluations_client" not in _indexes("evaluations"):
        op.create_index(op.f("ix_evaluations_client"), "evaluations", ["client"], unique=False)


def downgrade() -> None:
    op.drop_index(op.f("ix_evaluations_client"), table_name="evaluations")
    with op.batch_alter_table("evaluations") as batch:
        batch.drop_column("client")
    with op.batch_alter_table("participants") as batch:
        batch.drop_column("events")
        batch.drop_column("claimed_pid")
        batch.drop_column("panel_session")
