"""Records as the schema rows they are stored as: the write side of :func:`~mindmeld_lfd.store.frames.study_record`
and :func:`~mindmeld_lfd.store.frames.participant_record`.

Each builds a new, unflushed row; :class:`~mindmeld_lfd.store.store.StudyStore` adds it in its transaction.
"""

from __future__ import annotations

from datetime import UTC, datetime

from mindmeld_lfd import __version__
from mindmeld_lfd.store.records import ParticipantRecord, StudyRecord, TrialRecord
from mindmeld_lfd.store.schema import Participant, Study, Trial


def study_row(record: StudyRecord) -> Study:
    """A new study's row, stamped with this package's version and now where the record gives neither."""
    return Study(
        name=record.name,
        kind=record.kind,
        config=record.config,
        seed=record.seed,
        code_version=record.code_version or __version__,
        created_at=record.created_at or datetime.now(UTC),
    )


def participant_row(study_id: int, record: ParticipantRecord) -> Participant:
    """A new participant's row in study ``study_id``, pending."""
    return Participant(
        study_id=study_id,
        pseudonym=record.participant,
        group_name=record.group,
        condition_order=list(record.condition_order),
        true_style=record.true_style,
        synthetic=record.synthetic,
        status="pending",
    )


def trial_row(participant_id: int, trial: TrialRecord) -> Trial:
    """A finished trial's row, without its tick series (stored beside it, keyed by the row's id)."""
    return Trial(
        participant_id=participant_id,
        kind=trial.kind,
        condition=trial.condition,
        iteration=trial.iteration,
        task=trial.task,
        goal_reached=trial.goal_reached,
        collided=trial.collided,
        final_distance=trial.final_distance,
        steps=trial.steps,
        duration=trial.duration,
        started_at=trial.started_at,
        ended_at=trial.ended_at,
    )
