"""Study controls (issue 11): study state and publication, participant status, condition, panel ids,
comprehension attempts, decline and withdrawal times; per-trial step limits; evaluations on a study's levels.

Revision ID: 0003_study_controls
Revises: 0002_hardening_columns
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003_study_controls"
down_revision = "0002_hardening_columns"
branch_labels = None
depends_on = None

PARTICIPANT_COLUMNS = [
    ("status", lambda: sa.Column("status", sa.String(length=16), server_default="active", nullable=False)),
    ("status_reason", lambda: sa.Column("status_reason", sa.Text(), nullable=True)),
    ("condition", lambda: sa.Column("condition", sa.String(length=64), nullable=True)),
    ("panel_study", lambda: sa.Column("panel_study", sa.String(length=128), nullable=True)),
    ("panel_session_id", lambda: sa.Column("panel_session_id", sa.String(length=128), nullable=True)),
    ("panel_assignment", lambda: sa.Column("panel_assignment", sa.String(length=128), nullable=True)),
    ("panel_hit", lambda: sa.Column("panel_hit", sa.String(length=128), nullable=True)),
    ("comprehension_attempts",
     lambda: sa.Column("comprehension_attempts", sa.Integer(), server_default="0", nullable=False)),
    ("declined_at", lambda: sa.Column("declined_at", sa.DateTime(), nullable=True)),
    ("withdrawn_at", lambda: sa.Column("withdrawn_at", sa.DateTime(), nullable=True)),
]


def upgrade() -> None:
    # plain ADD COLUMNs (SQLite takes them in place; a batch rebuild would drop tables others reference)
    op.add_column("studies", sa.Column("state", sa.String(length=16), server_default="open", nullable=False))
    op.add_column("studies", sa.Column("published", sa.Boolean(), server_default="0", nullable=False))
    for _, column in PARTICIPANT_COLUMNS:
        op.add_column("participants", column())
    # participants who finished before statuses existed are complete
    op.execute("UPDATE participants SET status = 'complete' WHERE completed_at IS NOT NULL")
    op.add_column("episodes", sa.Column("max_steps", sa.Integer(), nullable=True))
    # no foreign key: SQLite cannot add one in place, and the server checks the study itself
    op.add_column("evaluations", sa.Column("study_id", sa.Integer(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("evaluations") as batch:
        batch.drop_column("study_id")
    with op.batch_alter_table("episodes") as batch:
        batch.drop_column("max_steps")
    with op.batch_alter_table("participants") as batch:
        for name, _ in reversed(PARTICIPANT_COLUMNS):
            batch.drop_column(name)
    with op.batch_alter_table("studies") as batch:
        batch.drop_column("published")
        batch.drop_column("state")
