"""Participants say whether they are a synthetic teacher (a bot of the study app, a simulated person) or a person.

A people study run with the study app can also have bots in it (``mindmeld-lfd bot``); without this flag their
data could not be told from people's. What was stored before is marked as follows: a study the study app ran (one
of its participants was given a link: a ``participant_link`` event) keeps its participants as people, except any
with a true style (the study app stores none, for people and bots alike; its bots of before cannot be told from
people); every participant of a study without a link event is a simulated synthetic teacher (a simulated study's
built-in teachers have a true style, ``--teacher-factory`` ones none), and so is marked.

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
    columns = ("id", "study_id", "true_style", "synthetic")
    types = (sa.Integer(), sa.Integer(), sa.JSON(), sa.Boolean())
    participants = sa.table("participants", *(sa.column(n, t) for n, t in zip(columns, types, strict=True)))
    linked = participants.alias("linked")  # the participants of the studies the study app ran
    events = sa.table("events", sa.column("participant_id", sa.Integer()), sa.column("kind", sa.String()))
    people_studies = (
        sa.select(linked.c.study_id)
        .select_from(linked.join(events, events.c.participant_id == linked.c.id))
        .where(events.c.kind == "participant_link")
    )
    style = sa.cast(participants.c.true_style, sa.Text())  # a stored None is the JSON text 'null', not SQL NULL
    has_style = sa.and_(style.is_not(None), style != "null")
    simulated = participants.c.study_id.not_in(people_studies)
    op.execute(participants.update().where(sa.or_(has_style, simulated)).values(synthetic=sa.true()))


def downgrade() -> None:
    op.drop_column("participants", "synthetic")
