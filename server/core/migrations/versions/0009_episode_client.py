"""Which front end played a participant's episode: `episodes.client` is "page" (the browser's play
page), "viser" (the 3D viewer, `vsearch view --play --study`) or "page,viser" when one episode was
opened in both (a resume in the other). Every practice and trial episode before this revision was
played on the page, the only client there was, and is marked so; API and agent episodes stay NULL.

Revision ID: 0009_episode_client
Revises: 0008_rate_buckets
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0009_episode_client"
down_revision = "0008_rate_buckets"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # a plain ADD COLUMN (SQLite takes it in place; a batch rebuild would drop tables others reference)
    op.add_column("episodes", sa.Column("client", sa.String(length=32), nullable=True))
    op.execute("UPDATE episodes SET client = 'page' WHERE kind IN ('practice', 'trial')")


def downgrade() -> None:
    # SQLite (3.35+) drops a plain column in place
    op.drop_column("episodes", "client")
