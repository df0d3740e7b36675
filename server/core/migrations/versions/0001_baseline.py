"""The schema of the release before migrations (git 32e42b9): the baseline.

A database created before vsearch used Alembic has these tables and no alembic_version table;
`server.core.migrate` stamps it at this revision (or recognises the later columns, see 0002).

Revision ID: 0001_baseline
Revises:
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001_baseline"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('evaluations',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('env', sa.String(length=32), nullable=False),
    sa.Column('grid_h', sa.Integer(), nullable=False),
    sa.Column('grid_w', sa.Integer(), nullable=False),
    sa.Column('agent', sa.String(length=128), nullable=False),
    sa.Column('episodes', sa.Integer(), nullable=False),
    sa.Column('runs', sa.Integer(), nullable=False),
    sa.Column('seed', sa.BigInteger(), nullable=False),
    sa.Column('deterministic', sa.Boolean(), nullable=False),
    sa.Column('status', sa.String(length=16), nullable=False),
    sa.Column('done', sa.Integer(), nullable=False),
    sa.Column('total', sa.Integer(), nullable=False),
    sa.Column('metrics', sa.JSON(), nullable=True),
    sa.Column('error', sa.Text(), nullable=True),
    sa.Column('attempts', sa.Integer(), nullable=False),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.Column('started_at', sa.DateTime(), nullable=True),
    sa.Column('finished_at', sa.DateTime(), nullable=True),
    sa.PrimaryKeyConstraint('id')
    )
    op.create_table('policies',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('name', sa.String(length=128), nullable=False),
    sa.Column('kind', sa.String(length=16), nullable=True),
    sa.Column('env', sa.String(length=32), nullable=True),
    sa.Column('grid_h', sa.Integer(), nullable=True),
    sa.Column('grid_w', sa.Integer(), nullable=True),
    sa.Column('size', sa.Integer(), nullable=False),
    sa.Column('sha256', sa.String(length=64), nullable=False),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.PrimaryKeyConstraint('id')
    )
    op.create_table('server_config',
    sa.Column('key', sa.String(length=64), nullable=False),
    sa.Column('value', sa.Text(), nullable=False),
    sa.PrimaryKeyConstraint('key')
    )
    op.create_table('studies',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('slug', sa.String(length=64), nullable=False),
    sa.Column('title', sa.String(length=200), nullable=False),
    sa.Column('protocol_toml', sa.Text(), nullable=False),
    sa.Column('protocol', sa.JSON(), nullable=False),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('slug')
    )
    op.create_table('participants',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('study_id', sa.Integer(), nullable=False),
    sa.Column('pid', sa.String(length=128), nullable=False),
    sa.Column('token', sa.String(length=64), nullable=False),
    sa.Column('order_seed', sa.BigInteger(), nullable=False),
    sa.Column('phase', sa.String(length=16), nullable=False),
    sa.Column('practice_index', sa.Integer(), nullable=False),
    sa.Column('trial_index', sa.Integer(), nullable=False),
    sa.Column('completion_code', sa.String(length=64), nullable=True),
    sa.Column('answers', sa.JSON(), nullable=True),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.Column('consent_at', sa.DateTime(), nullable=True),
    sa.Column('instructions_at', sa.DateTime(), nullable=True),
    sa.Column('trials_done_at', sa.DateTime(), nullable=True),
    sa.Column('completed_at', sa.DateTime(), nullable=True),
    sa.ForeignKeyConstraint(['study_id'], ['studies.id'], ),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('study_id', 'pid'),
    sa.UniqueConstraint('token')
    )
    op.create_table('replays',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('env', sa.String(length=32), nullable=False),
    sa.Column('grid_h', sa.Integer(), nullable=False),
    sa.Column('grid_w', sa.Integer(), nullable=False),
    sa.Column('level', sa.BigInteger(), nullable=False),
    sa.Column('player', sa.String(length=16), nullable=False),
    sa.Column('agent', sa.String(length=128), nullable=False),
    sa.Column('steps', sa.Integer(), nullable=False),
    sa.Column('success', sa.Boolean(), nullable=False),
    sa.Column('spl', sa.Double(), nullable=False),
    sa.Column('data', sa.JSON(), nullable=False),
    sa.Column('memory', sa.LargeBinary(), nullable=True),
    sa.Column('has_memory', sa.Boolean(), nullable=False),
    sa.Column('episode_id', sa.String(length=32), nullable=True),
    sa.Column('evaluation_id', sa.String(length=32), nullable=True),
    sa.Column('run', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.ForeignKeyConstraint(['evaluation_id'], ['evaluations.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    op.create_index(op.f('ix_replays_evaluation_id'), 'replays', ['evaluation_id'], unique=False)
    op.create_index('ix_replays_lookup', 'replays', ['env', 'level', 'player'], unique=False)
    op.create_table('episodes',
    sa.Column('id', sa.String(length=32), nullable=False),
    sa.Column('env', sa.String(length=32), nullable=False),
    sa.Column('grid_h', sa.Integer(), nullable=False),
    sa.Column('grid_w', sa.Integer(), nullable=False),
    sa.Column('level', sa.BigInteger(), nullable=False),
    sa.Column('kind', sa.String(length=16), nullable=False),
    sa.Column('agent', sa.String(length=128), nullable=True),
    sa.Column('participant_id', sa.String(length=32), nullable=True),
    sa.Column('index', sa.Integer(), nullable=True),
    sa.Column('start_row', sa.Integer(), nullable=False),
    sa.Column('start_col', sa.Integer(), nullable=False),
    sa.Column('row', sa.Integer(), nullable=False),
    sa.Column('col', sa.Integer(), nullable=False),
    sa.Column('step', sa.Integer(), nullable=False),
    sa.Column('found', sa.Integer(), nullable=False),
    sa.Column('num_targets', sa.Integer(), nullable=False),
    sa.Column('target_cells', sa.JSON(), nullable=False),
    sa.Column('shortest', sa.Integer(), nullable=False),
    sa.Column('terminated', sa.Boolean(), nullable=False),
    sa.Column('truncated', sa.Boolean(), nullable=False),
    sa.Column('replay_id', sa.String(length=32), nullable=True),
    sa.Column('created_at', sa.DateTime(), nullable=False),
    sa.Column('finished_at', sa.DateTime(), nullable=True),
    sa.ForeignKeyConstraint(['participant_id'], ['participants.id'], ),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('participant_id', 'kind', 'index', name='uq_episodes_participant_slot')
    )
    op.create_table('events',
    sa.Column('id', sa.Integer(), autoincrement=True, nullable=False),
    sa.Column('participant_id', sa.String(length=32), nullable=False),
    sa.Column('episode_id', sa.String(length=32), nullable=True),
    sa.Column('type', sa.String(length=32), nullable=False),
    sa.Column('client_ts', sa.Double(), nullable=True),
    sa.Column('server_ts', sa.DateTime(), nullable=False),
    sa.Column('detail', sa.JSON(), nullable=True),
    sa.ForeignKeyConstraint(['participant_id'], ['participants.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    op.create_index(op.f('ix_events_participant_id'), 'events', ['participant_id'], unique=False)
    op.create_table('steps',
    sa.Column('id', sa.Integer(), autoincrement=True, nullable=False),
    sa.Column('episode_id', sa.String(length=32), nullable=False),
    sa.Column('seq', sa.Integer(), nullable=False),
    sa.Column('action', sa.Integer(), nullable=False),
    sa.Column('row', sa.Integer(), nullable=False),
    sa.Column('col', sa.Integer(), nullable=False),
    sa.Column('reward', sa.Double(), nullable=False),
    sa.Column('found_now', sa.Integer(), nullable=False),
    sa.Column('found', sa.Integer(), nullable=False),
    sa.Column('terminated', sa.Boolean(), nullable=False),
    sa.Column('truncated', sa.Boolean(), nullable=False),
    sa.Column('server_ts', sa.DateTime(), nullable=False),
    sa.Column('client_ts', sa.Double(), nullable=True),
    sa.ForeignKeyConstraint(['episode_id'], ['episodes.id'], ),
    sa.PrimaryKeyConstraint('id'),
    sa.UniqueConstraint('episode_id', 'seq', name='uq_steps_episode_seq')
    )


def downgrade() -> None:
    op.drop_table('steps')
    op.drop_index(op.f('ix_events_participant_id'), table_name='events')
    op.drop_table('events')
    op.drop_table('episodes')
    op.drop_index('ix_replays_lookup', table_name='replays')
    op.drop_index(op.f('ix_replays_evaluation_id'), table_name='replays')
    op.drop_table('replays')
    op.drop_table('participants')
    op.drop_table('studies')
    op.drop_table('server_config')
    op.drop_table('policies')
    op.drop_table('evaluations')
