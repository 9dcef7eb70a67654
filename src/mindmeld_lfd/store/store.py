"""The study store: the one place study data lives, written by the study runner and the study app, read by analysis.

Each write method is one transaction: a trial and its tick series are committed
together when the trial ends, so a crash loses at most the trial in progress. A
resumed runner skips the participants in :meth:`StudyStore.completed_participants`
and restarts one that was cut off with ``begin_participant(..., reset=True)``, which
deletes what that participant had written (its events stay, with a ``reset`` event
added) in the same transaction that starts it again.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from sqlalchemy import delete, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from mindmeld_lfd.errors import ParticipantBusyError, StoreError
from mindmeld_lfd.provenance import software_versions, version_changes
from mindmeld_lfd.store import frames, rows
from mindmeld_lfd.store.engine import check_writable, database_url, make_engine, migrate
from mindmeld_lfd.store.enrolment import StoreEnrolment
from mindmeld_lfd.store.records import (
    EmbeddingRecord,
    EventRecord,
    ParticipantRecord,
    PolicyRecord,
    StudyRecord,
    SurveyResponse,
    TrialRecord,
)
from mindmeld_lfd.store.schema import (
    Embedding,
    Event,
    Participant,
    Policy,
    Study,
    SurveyAnswer,
    Trial,
    TrialTicks,
)
from mindmeld_lfd.store.ticks import decode_ticks, encode_ticks


def _now() -> datetime:
    return datetime.now(UTC)


class StudyStore(StoreEnrolment):
    """A study database opened at a path (SQLite) or SQLAlchemy URL, its schema at the head revision."""

    # ------------------------------------------------------------ opening
    @classmethod
    def open(cls, target: str | Path, *, create: bool = False) -> StudyStore:
        """Open the store at ``target`` (a path to a SQLite file, or a SQLAlchemy URL), upgrading an older schema.

        Without ``create`` the database must already hold a study schema. With ``create`` (a writer: the study
        runner, ``serve``) a database this process cannot write is refused at once (``check_writable``).
        """
        url = database_url(target)
        engine = make_engine(url, create=create)
        try:
            if create:
                check_writable(engine)
            revision = migrate(engine, create=create)
        except BaseException:
            engine.dispose()
            raise
        return cls(engine, revision)

    @classmethod
    def create(cls, target: str | Path) -> StudyStore:
        """Open the store at ``target``, making the file and the schema if they are not there yet."""
        return cls.open(target, create=True)

    # ------------------------------------------------------------ studies and participants
    def _write_retrying_conflict(self, write):
        """Run ``write(session)`` in a write transaction, once more if a unique key conflicted.

        On PostgreSQL two processes can both find a study missing and both insert it; the second one's
        conflict is retried, and the retry finds the row the first one wrote. (SQLite writers never race:
        each write transaction holds the write lock from its start.)
        """
        if self._current_unit() is not None:  # inside a unit the conflict is the unit's to retry (enrol)
            with self._write() as session:
                return write(session)
        try:
            with self._write() as session:
                return write(session)
        except IntegrityError:
            with self._write() as session:
                return write(session)

    def add_study(self, record: StudyRecord) -> StudyRecord:
        """Add a study, or return the stored one if a study of that name has the same kind, config and seed."""
        return self._write_retrying_conflict(lambda session: self._add_study(session, record))

    def _add_study(self, session: Session, record: StudyRecord) -> StudyRecord:
        row = session.scalar(select(Study).where(Study.name == record.name))
        if row is None:
            row = rows.study_row(record)
            session.add(row)
            session.flush()
        for field in ("kind", "config", "seed"):
            if getattr(row, field) != getattr(record, field):
                raise StoreError(
                    f"study {record.name!r} is already in {self.url} with {field} {getattr(row, field)!r}, "
                    f"not {getattr(record, field)!r}; give the new study another name or database"
                )
        return frames.study_record(row)

    def add_participants(self, study: str, records: Iterable[ParticipantRecord]) -> int:
        """Add participants to ``study`` in one transaction; return how many were new.

        A participant already stored with the same group, condition order and true style is left as it is
        (a resumed runner adds its participants again; its ``synthetic`` flag too, which a store written before the
        flag may hold otherwise); one stored differently is refused, and nothing is added.
        """
        records = list(records)
        seen: set[str] = set()
        for record in records:
            if record.participant in seen:
                raise StoreError(f"participant {record.participant!r} is given twice for study {study!r}")
            seen.add(record.participant)
        return self._write_retrying_conflict(lambda session: self._add_participants(session, study, records))

    def _add_participants(self, session: Session, study: str, records: list[ParticipantRecord]) -> int:
        added = 0
        study_row = self._study_row(session, study)
        existing = {
            row.pseudonym: row
            for row in session.scalars(select(Participant).where(Participant.study_id == study_row.id))
        }
        for record in records:
            row = existing.get(record.participant)
            if row is None:
                session.add(rows.participant_row(study_row.id, record))
                added += 1
                if (unit := self._current_unit()) is not None:
                    unit.added.append(record.participant)
                continue
            stored = frames.participant_record(row)
            for field in ("group", "condition_order", "true_style"):
                if getattr(stored, field) != getattr(record, field):
                    raise StoreError(
                        f"participant {record.participant!r} of study {study!r} is stored with {field} "
                        f"{getattr(stored, field)!r}, not {getattr(record, field)!r}"
                    )
        session.flush()
        return added

    def begin_participant(self, study: str, participant: str, *, reset: bool = False) -> None:
        """Mark a pending participant in progress (a ``begin`` event with the software versions of this process).

        A participant already in progress was cut off (or is running in another process): with ``reset``
        its trials, embeddings, policies and surveys are deleted and it starts again, in one transaction;
        without, it is refused (:class:`ParticipantBusyError`). A complete participant is refused (the same).
        """
        with self._write() as session:
            row = self._participant_row(session, study, participant)
            if row.status == "complete":
                raise ParticipantBusyError(f"participant {participant!r} of study {study!r} is complete; skip it")
            if row.status == "in_progress":
                if not reset:
                    raise ParticipantBusyError(
                        f"participant {participant!r} of study {study!r} is already in progress (cut off, or running "
                        "elsewhere); begin_participant(..., reset=True) deletes its data and starts it again"
                    )
                self._delete_data(session, row)
            row.status = "in_progress"
            row.started_at = _now()
            row.completed_at = None
            # the software this participant's data is computed with (mindmeld_lfd.provenance), people's included
            payload = {"reset": reset, "software": software_versions()}
            session.add(Event(participant_id=row.id, time=row.started_at, kind="begin", payload=payload))

    def reset_participant(self, study: str, participant: str, *, force: bool = False) -> dict[str, int]:
        """Delete what a participant wrote (not its events) and mark it pending; return the rows deleted per table.

        A complete participant is reset only with ``force``.
        """
        with self._write() as session:
            row = self._participant_row(session, study, participant)
            if row.status == "complete" and not force:
                raise StoreError(
                    f"participant {participant!r} of study {study!r} is complete; reset_participant(..., force=True) "
                    "deletes its data anyway"
                )
            deleted = self._delete_data(session, row)
            row.status, row.started_at, row.completed_at = "pending", None, None
            session.add(Event(participant_id=row.id, time=_now(), kind="reset", payload=deleted))
        return deleted

    @staticmethod
    def _delete_data(session: Session, row: Participant) -> dict[str, int]:
        trial_ids = select(Trial.id).where(Trial.participant_id == row.id)
        deleted = {"trial_ticks": session.execute(delete(TrialTicks).where(TrialTicks.trial_id.in_(trial_ids)))}
        for table in (Trial, Embedding, Policy, SurveyAnswer):
            deleted[table.__tablename__] = session.execute(delete(table).where(table.participant_id == row.id))
        return {name: result.rowcount for name, result in deleted.items()}

    def mark_complete(self, study: str, participant: str) -> None:
        """Mark an in-progress participant complete: a resumed runner skips it."""
        with self._write() as session:
            row = self._writable_participant(session, study, participant)
            row.status = "complete"
            row.completed_at = _now()
            session.add(Event(participant_id=row.id, time=row.completed_at, kind="complete", payload={}))

    # ------------------------------------------------------------ what a participant produces
    def record_trial(self, study: str, trial: TrialRecord) -> int:
        """Commit one finished trial with its tick series, atomically; return its id.

        Either the trial and all its ticks are in the database afterwards, or (on any error) nothing of it.
        A trial whose key (participant, kind, condition, iteration, task) is already stored is refused.
        """
        with self._write() as session:
            participant = self._writable_participant(session, study, trial.participant)
            key = {
                "kind": trial.kind,
                "condition": trial.condition,
                "iteration": trial.iteration,
                "task": trial.task,
            }
            duplicate = session.scalar(
                select(Trial.id).where(
                    Trial.participant_id == participant.id, *(getattr(Trial, k) == v for k, v in key.items())
                )
            )
            if duplicate is not None:
                raise ParticipantBusyError(
                    f"trial {key} of participant {trial.participant!r} in study {study!r} is already recorded "
                    f"(trial {duplicate}); a participant that was cut off restarts with "
                    "begin_participant(..., reset=True)"
                )
            row = rows.trial_row(participant.id, trial)
            session.add(row)
            try:
                session.flush()  # the trial's id, for its ticks, inside the same transaction
            except IntegrityError:  # the same trial written meanwhile by another process (PostgreSQL)
                raise ParticipantBusyError(
                    f"trial {key} of participant {trial.participant!r} is already recorded"
                ) from None
            if trial.ticks is not None:
                columns = trial.ticks.columns()
                session.add(
                    TrialTicks(
                        trial_id=row.id,
                        n_ticks=len(trial.ticks),
                        columns=",".join(columns),
                        data=encode_ticks(trial.ticks),
                    )
                )
        return row.id

    def record_corrections(self, study: str, participant: str, corrected: Mapping[str, np.ndarray]) -> int:
        """Fill the ``corrected`` column (MIND MELD's ``a_t + d_hat_t``) of a participant's calibration trials,
        one array per task, in one transaction; return how many trials were filled.

        MIND MELD corrects a person's calibration labels once their embedding is known, which for a calibration
        participant is after their part ended: this is the one write a complete participant accepts, and it
        only fills a column that is empty. A trial that already holds corrections is left as it is (a resumed
        run asking again changes nothing); a task without a calibration trial, a length other than the trial's
        tick count, or a non-finite value refuses the whole call and writes nothing.
        """
        filled = 0
        with self._write() as session:
            row = self._participant_row(session, study, participant)
            trials = {
                trial.task: trial
                for trial in session.scalars(
                    select(Trial).where(Trial.participant_id == row.id, Trial.kind == "calibration")
                )
            }
            for task, values in corrected.items():
                values = np.asarray(values, dtype=np.float64)
                trial = trials.get(task)
                if trial is None:
                    raise StoreError(
                        f"participant {participant!r} of study {study!r} has no calibration trial of task {task!r}; "
                        "nothing was written"
                    )
                ticks_row = session.get(TrialTicks, trial.id)
                if ticks_row is None or values.shape != (ticks_row.n_ticks,) or not np.isfinite(values).all():
                    expected = "no tick series" if ticks_row is None else f"{ticks_row.n_ticks} finite values"
                    raise StoreError(
                        f"corrected labels of participant {participant!r}, task {task!r}: got {values.size} values "
                        f"(finite: {bool(np.isfinite(values).all())}), the trial has {expected}; nothing was written"
                    )
                series = decode_ticks(ticks_row.data, trial_id=trial.id)
                if series.corrected is not None:
                    continue
                series = dataclasses.replace(series, corrected=values)
                ticks_row.columns = ",".join(series.columns())
                ticks_row.data = encode_ticks(series)
                filled += 1
        return filled

    def record_embedding(self, study: str, record: EmbeddingRecord) -> None:
        """Store a participant's embedding ``w^(p)`` inferred from ``record.source`` (once per source).

        An embedding is derived from what the participant did, so it may also come after their part ended
        (a calibration participant's embedding is learned when MIND MELD is fitted on the whole group):
        the participant must have begun (in progress or complete)."""
        self._add_unique(
            study,
            record.participant,
            lambda pid: Embedding(participant_id=pid, source=record.source, vector=list(record.vector)),
            f"embedding from {record.source!r}",
            derived=True,
        )

    def record_policy(self, study: str, record: PolicyRecord) -> None:
        """Store where a policy's weights were saved and their SHA-256 (once per condition and iteration)."""
        self._add_unique(
            study,
            record.participant,
            lambda pid: Policy(
                participant_id=pid,
                condition=record.condition,
                iteration=record.iteration,
                path=record.path,
                sha256=record.sha256,
            ),
            f"policy of condition {record.condition!r} iteration {record.iteration}",
        )

    def record_survey(self, study: str, responses: Iterable[SurveyResponse]) -> int:
        """Store questionnaire answers in one transaction (each item once per participant); return how many."""
        responses = list(responses)
        with self._write() as session:
            for response in responses:
                participant = self._writable_participant(session, study, response.participant)
                session.add(
                    SurveyAnswer(
                        participant_id=participant.id,
                        instrument=response.instrument,
                        item=response.item,
                        response=str(response.response),
                        value=response.value,
                    )
                )
                try:
                    session.flush()
                except IntegrityError:
                    raise ParticipantBusyError(
                        f"participant {response.participant!r} of study {study!r} already answered "
                        f"{response.instrument!r} item {response.item!r}; nothing of this survey was written"
                    ) from None
        return len(responses)

    def note_software(self, study: str, participant: str) -> list[str]:
        """On resuming a participant in progress: log a ``software`` event when this process's versions differ from
        those their data so far was computed with (their latest ``begin`` or ``software`` event); the changes
        (:func:`~mindmeld_lfd.provenance.version_changes`; empty: nothing logged)."""
        current = software_versions()
        with self._write() as session:
            row = self._participant_row(session, study, participant)
            last = session.scalars(
                select(Event)
                .where(Event.participant_id == row.id, Event.kind.in_(("begin", "software")))
                .order_by(Event.time.desc(), Event.id.desc())
                .limit(1)
            ).first()
            if last is None:  # never begun: begin_participant records the software
                return []
            recorded = last.payload.get("software") if isinstance(last.payload, dict) else None
            changes = version_changes(recorded, current) if recorded else ["versions before not recorded"]
            if changes:
                session.add(Event(participant_id=row.id, time=_now(), kind="software", payload={"software": current}))
            return changes

    def record_event(self, study: str, record: EventRecord) -> None:
        """Log an event of a participant (any status: events are the study's history and survive a reset)."""
        with self._write() as session:
            participant = self._participant_row(session, study, record.participant)
            session.add(
                Event(participant_id=participant.id, time=record.time, kind=record.kind, payload=record.payload)
            )

    def _add_unique(self, study: str, participant: str, make, what: str, *, derived: bool = False) -> None:
        with self._write() as session:
            if derived:
                row = self._participant_row(session, study, participant)
                if row.status == "pending":
                    raise StoreError(
                        f"participant {participant!r} of study {study!r} is pending: begin_participant first"
                    )
            else:
                row = self._writable_participant(session, study, participant)
            session.add(make(row.id))
            try:
                session.flush()
            except IntegrityError:
                raise ParticipantBusyError(
                    f"the {what} of participant {participant!r} in study {study!r} is already stored"
                ) from None
