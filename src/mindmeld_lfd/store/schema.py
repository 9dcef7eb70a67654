"""The tables of the study database, as SQLAlchemy 2 typed ORM classes.

This is the schema the code reads and writes; the migration scripts in
``store/migrations/versions`` build it, and a test checks that the two agree.
Every type is dialect-neutral (SQLite by default, PostgreSQL for a multi-site study):
JSON for nested values, LargeBinary for a trial's tick series, and times as UTC.
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
    false,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from mindmeld_lfd.store.records import CONDITIONS, GROUPS, PARTICIPANT_STATUSES, STUDY_KINDS, TRIAL_KINDS

NAME = String(128)
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}
"""Named constraints, so that a later migration can alter them on every dialect."""


def _one_of(column: str, choices: tuple[str, ...]) -> str:
    return f"{column} IN ({', '.join(repr(c) for c in choices)})"


class UTCDateTime(TypeDecorator):
    """An aware datetime stored as naive UTC (SQLite keeps no offset), read back aware in UTC."""

    impl = DateTime
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is None:
            return None
        return value.astimezone(UTC).replace(tzinfo=None)

    def process_result_value(self, value, dialect):
        return None if value is None else value.replace(tzinfo=UTC)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)


class Study(Base):
    __tablename__ = "studies"
    __table_args__ = (CheckConstraint(_one_of("kind", STUDY_KINDS), name="kind"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(NAME, unique=True)
    kind: Mapped[str] = mapped_column(String(32))
    config: Mapped[dict] = mapped_column(JSON)
    seed: Mapped[int] = mapped_column(BigInteger)
    code_version: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(UTCDateTime)

    participants: Mapped[list[Participant]] = relationship(back_populates="study", cascade="all, delete-orphan")


class Participant(Base):
    __tablename__ = "participants"
    __table_args__ = (
        UniqueConstraint("study_id", "pseudonym", name="uq_participants_study_pseudonym"),
        CheckConstraint(_one_of("group_name", GROUPS), name="group_name"),
        CheckConstraint(_one_of("status", PARTICIPANT_STATUSES), name="status"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id", ondelete="CASCADE"), index=True)
    pseudonym: Mapped[str] = mapped_column(NAME)
    group_name: Mapped[str] = mapped_column(String(32))
    condition_order: Mapped[list] = mapped_column(JSON)
    true_style: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    synthetic: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    """A synthetic teacher (a simulated participant, a bot in the study app), not a person (revision 0002)."""
    status: Mapped[str] = mapped_column(String(16), default="pending")
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
    completed_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)

    study: Mapped[Study] = relationship(back_populates="participants")


class Trial(Base):
    __tablename__ = "trials"
    __table_args__ = (
        UniqueConstraint("participant_id", "kind", "condition", "iteration", "task", name="uq_trials_key"),
        CheckConstraint(_one_of("kind", TRIAL_KINDS), name="kind"),
        CheckConstraint(_one_of("condition", CONDITIONS), name="condition"),
        CheckConstraint("iteration >= 0", name="iteration"),
        CheckConstraint("final_distance >= 0", name="final_distance"),
        CheckConstraint("steps >= 0", name="steps"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    condition: Mapped[str] = mapped_column(String(16))
    iteration: Mapped[int] = mapped_column(Integer)
    task: Mapped[str] = mapped_column(NAME)
    goal_reached: Mapped[bool]
    collided: Mapped[bool]
    final_distance: Mapped[float] = mapped_column(Float(53))
    steps: Mapped[int] = mapped_column(Integer)
    duration: Mapped[float] = mapped_column(Float(53))
    started_at: Mapped[datetime] = mapped_column(UTCDateTime)
    ended_at: Mapped[datetime] = mapped_column(UTCDateTime)


class TrialTicks(Base):
    """One row per trial: the whole tick series as one Parquet blob (see docs/store.md for why)."""

    __tablename__ = "trial_ticks"

    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), primary_key=True)
    n_ticks: Mapped[int] = mapped_column(Integer)
    columns: Mapped[str] = mapped_column(String(256))
    data: Mapped[bytes] = mapped_column(LargeBinary)


class Embedding(Base):
    __tablename__ = "embeddings"
    __table_args__ = (UniqueConstraint("participant_id", "source", name="uq_embeddings_key"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    source: Mapped[str] = mapped_column(NAME)
    vector: Mapped[list] = mapped_column(JSON)


class Policy(Base):
    __tablename__ = "policies"
    __table_args__ = (
        UniqueConstraint("participant_id", "condition", "iteration", name="uq_policies_key"),
        CheckConstraint(_one_of("condition", CONDITIONS), name="condition"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    condition: Mapped[str] = mapped_column(String(16))
    iteration: Mapped[int] = mapped_column(Integer)
    path: Mapped[str] = mapped_column(Text)
    sha256: Mapped[str] = mapped_column(String(64))


class Event(Base):
    __tablename__ = "events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    time: Mapped[datetime] = mapped_column(UTCDateTime)
    kind: Mapped[str] = mapped_column(NAME)
    payload: Mapped[dict] = mapped_column(JSON)


class SurveyAnswer(Base):
    __tablename__ = "survey_responses"
    __table_args__ = (UniqueConstraint("participant_id", "instrument", "item", name="uq_survey_responses_key"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id", ondelete="CASCADE"), index=True)
    instrument: Mapped[str] = mapped_column(NAME)
    item: Mapped[str] = mapped_column(NAME)
    response: Mapped[str] = mapped_column(Text)
    value: Mapped[float | None] = mapped_column(Float(53), nullable=True)
