"""Participants say whether they are a synthetic teacher (a bot of the study app, a simulated person) or a person.

A people study run with the study app can also have bots in it (``mindmeld-lfd bot``); without this flag their
data could not be told from people's. Every participant stored before reads as a person, except those with a true
style: only a simulated study's built-in synthetic teachers have one (the study app stores none, for people and
bots alike), so they are marked synthetic here.

Revision ID: 0002_participant_synthetic
Revises: 0001_initial
Create Date: 2026-12-24
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002_participant_synthetic"
down_revision = "0001_initial"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # ALTER TABLE ... ADD COLUMN on every dialect (no batch copy of the table: on SQLite that would drop it, and
    # with foreign keys on, every row that references it)
    op.add_column("participants", sa.Column("synthetic", sa.Boolean(), nullable=False, server_default=sa.false()))
    participants = sa.table("participants", sa.column("true_style", sa.JSON()), sa.column("synthetic", sa.Boolean()))
    style = sa.cast(participants.c.true_style, sa.Text())  # a stored None is the JSON text 'null', not SQL NULL
    op.execute(participants.update().where(style.is_not(None), style != "null").values(synthetic=sa.true()))


def downgrade() -> None:
    op.drop_column("participants", "synthetic")
