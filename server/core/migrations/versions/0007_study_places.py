"""Study places and pools: each participant's own trial levels, when it was last seen, and time-outs.

`participants.trial_levels` holds the levels a participant was assigned from the study's pool at
consent (NULL: the whole pool, as for every participant before pools). `seen_at` is the last
request made with the participant's token, from which a consented participant's idle time counts;
`timed_out_at` is when an idle participant gave its place back. Two indexes serve the place
counts (over consented participants) and the lookup of a panel id's earlier joins.

Participants already in a study when this runs are given `seen_at` = now, so that an upgrade
(which restarts the server) never times out someone who is playing.

Revision ID: 0007_study_places
Revises: 0006_panel_session_hash_only
"""

from __future__ import annotations

from datetime import UTC, datetime

import sqlalchemy as sa
from alembic import op

revision = "0007_study_places"
down_revision = "0006_panel_session_hash_only"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # plain ADD COLUMNs (SQLite takes them in place; a batch rebuild would drop tables others reference)
    op.add_column("participants", sa.Column("trial_levels", sa.JSON(), nullable=True))
    op.add_column("participants", sa.Column("seen_at", sa.DateTime(), nullable=True))
    op.add_column("participants", sa.Column("timed_out_at", sa.DateTime(), nullable=True))
    participants = sa.table("participants", sa.column("seen_at", sa.DateTime()))
    op.get_bind().execute(sa.update(participants).values(seen_at=datetime.now(UTC).replace(tzinfo=None)))
    op.create_index("ix_participants_study_consent", "participants", ["study_id", "consent_at"])
    op.create_index("ix_participants_study_claimed", "participants", ["study_id", "claimed_pid"])


def downgrade() -> None:
    op.drop_index("ix_participants_study_claimed", table_name="participants")
    op.drop_index("ix_participants_study_consent", table_name="participants")
    # a timed-out participant is withdrawn to an older server: it holds no place there either
    op.execute("UPDATE participants SET status = 'withdrawn', phase = 'withdrawn' WHERE status = 'timed_out'")
    # SQLite (3.35+) drops a plain column in place; a batch rebuild would drop a table others reference
    for column in ("timed_out_at", "seen_at", "trial_levels"):
        op.drop_column("participants", column)
