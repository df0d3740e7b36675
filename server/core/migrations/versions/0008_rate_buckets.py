"""Per-client quotas shared by every worker process: one token bucket per quota and client address.

`rate_buckets` keeps, for a key `<quota>:<address>`, the tokens left and when they were counted
(unix seconds). Every worker of `vsearch serve --workers N` spends from the same row, in a write
transaction, so a quota holds as configured whatever the number of workers (server/core/quotas.py).
A row not touched for a quota's period is full again and is deleted.

Revision ID: 0008_rate_buckets
Revises: 0007_study_places
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0008_rate_buckets"
down_revision = "0007_study_places"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "rate_buckets",
        sa.Column("key", sa.String(length=160), nullable=False),
        sa.Column("tokens", sa.Float(), nullable=False),
        sa.Column("stamp", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("key"),
    )
    op.create_index("ix_rate_buckets_stamp", "rate_buckets", ["stamp"])


def downgrade() -> None:
    op.drop_index("ix_rate_buckets_stamp", table_name="rate_buckets")
    op.drop_table("rate_buckets")
