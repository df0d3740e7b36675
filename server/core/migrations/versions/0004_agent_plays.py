"""Agent plays (issue 12): an agent episode asked for over the API that outlives its request is
answered 202 and polled by id, as evaluations are.

Revision ID: 0004_agent_plays
Revises: 0003_study_controls
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004_agent_plays"
down_revision = "0003_study_controls"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "plays",
        sa.Column("id", sa.String(length=32), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("env", sa.String(length=32), nullable=False),
        sa.Column("agent", sa.String(length=128), nullable=False),
        sa.Column("level", sa.BigInteger(), nullable=False),
        sa.Column("episode_id", sa.String(length=32), nullable=True),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.Column("finished_at", sa.DateTime(), nullable=True),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index("ix_plays_status", "plays", ["status"])


def downgrade() -> None:
    op.drop_index("ix_plays_status", table_name="plays")
    op.drop_table("plays")
