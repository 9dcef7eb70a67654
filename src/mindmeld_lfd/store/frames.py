"""Reading the study store: stored rows as records and as tidy pandas DataFrames (one row per observation).

The readers are methods of :class:`~mindmeld_lfd.store.store.StudyStore` (through
:class:`StoreReads`); every frame has the same columns whether or not it has rows,
so that analysis code needs no special case for an empty study.
"""

from __future__ import annotations

import json
from collections.abc import Iterable

import numpy as np
import pandas as pd
from sqlalchemy import select

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store.export import status_summary
from mindmeld_lfd.store.records import (
    CONDITIONS,
    TICK_COLUMNS,
    TRIAL_KINDS,
    EventRecord,
    ParticipantRecord,
    StudyRecord,
    TickSeries,
)
from mindmeld_lfd.store.schema import Embedding, Event, Participant, Policy, Study, SurveyAnswer, Trial, TrialTicks
from mindmeld_lfd.store.sessions import StoreSessions
from mindmeld_lfd.store.ticks import decode_ticks

TRIAL_COLUMNS = (
    "trial_id",
    "participant",
    "kind",
    "condition",
    "iteration",
    "task",
    "goal_reached",
    "collided",
    "final_distance",
    "steps",
    "duration",
    "started_at",
    "ended_at",
)
PARTICIPANT_COLUMNS = (
    "participant",
    "group",
    "condition_order",
    "true_style",
    "synthetic",
    "status",
    "started_at",
    "completed_at",
)
TICK_KEY_COLUMNS = ("trial_id", "participant", "kind", "condition", "iteration", "task", "tick")
_TRIAL_TYPES = {
    "trial_id": "int64",
    "iteration": "int64",
    "goal_reached": "bool",
    "collided": "bool",
    "final_distance": "float64",
    "steps": "int64",
    "duration": "float64",
    "started_at": "time",
    "ended_at": "time",
}
_TICK_TYPES = {"trial_id": "int64", "iteration": "int64", "tick": "int64", **{name: "float64" for name in TICK_COLUMNS}}


def _frame(rows, columns: tuple[str, ...], types: dict[str, str]) -> pd.DataFrame:
    """A frame of ``rows`` with ``columns`` in order, each column of ``types`` cast (``time``: UTC datetimes)."""
    frame = pd.DataFrame(rows, columns=list(columns))
    for column, dtype in types.items():
        if dtype == "time":
            frame[column] = pd.to_datetime(frame[column], utc=True)
        else:
            frame[column] = frame[column].astype(dtype)
    return frame


def _check_filter(name: str, value: str | None, choices: tuple[str, ...]) -> None:
    if value is not None and value not in choices:
        raise StoreError(f"{name}={value!r} is not one of {', '.join(choices)}")


def study_record(row: Study) -> StudyRecord:
    """The record of a stored study."""
    return StudyRecord(row.name, row.kind, row.config, row.seed, row.code_version, row.created_at)


def participant_record(row: Participant) -> ParticipantRecord:
    """The record of a stored participant."""
    return ParticipantRecord(row.pseudonym, row.group_name, tuple(row.condition_order), row.true_style, row.synthetic)


class StoreReads(StoreSessions):
    """The read side of the study store (mixed into ``StudyStore``)."""

    def studies(self) -> list[str]:
        """The names of the studies in the store."""
        with self._read() as session:
            return list(session.scalars(select(Study.name).order_by(Study.name)))

    def study(self, name: str) -> StudyRecord:
        """The stored study ``name``, with its config and the time it was added."""
        with self._read() as session:
            return study_record(self._study_row(session, name))

    def participant(self, study: str, participant: str) -> tuple[ParticipantRecord, str]:
        """A stored participant's record and status (``pending``, ``in_progress`` or ``complete``)."""
        with self._read() as session:
            row = self._participant_row(session, study, participant)
            return participant_record(row), row.status

    def completed_participants(self, study: str) -> list[str]:
        """The participants of ``study`` marked complete, sorted: what a resumed runner skips."""
        with self._read() as session:
            study_row = self._study_row(session, study)
            query = select(Participant.pseudonym).where(
                Participant.study_id == study_row.id, Participant.status == "complete"
            )
            return sorted(session.scalars(query))

    def participants(self, study: str) -> pd.DataFrame:
        """One row per participant: group, condition order (comma-separated), true style (JSON or None),
        ``synthetic`` (a synthetic teacher -- simulated, or a bot in the study app -- not a person), status."""
        with self._read() as session:
            study_row = self._study_row(session, study)
            rows = [
                (
                    p.pseudonym,
                    p.group_name,
                    ",".join(p.condition_order),
                    None if p.true_style is None else json.dumps(p.true_style, sort_keys=True),
                    bool(p.synthetic),
                    p.status,
                    p.started_at,
                    p.completed_at,
                )
                for p in session.scalars(
                    select(Participant).where(Participant.study_id == study_row.id).order_by(Participant.pseudonym)
                )
            ]
        return _frame(rows, PARTICIPANT_COLUMNS, {"synthetic": "bool", "started_at": "time", "completed_at": "time"})

    def _trial_query(self, session, study, participant, kind, condition):
        _check_filter("kind", kind, TRIAL_KINDS)
        _check_filter("condition", condition, CONDITIONS)
        study_row = self._study_row(session, study)
        query = (
            select(Trial, Participant.pseudonym)
            .join(Participant, Trial.participant_id == Participant.id)
            .where(Participant.study_id == study_row.id)
        )
        if isinstance(participant, str):
            query = query.where(Participant.pseudonym == participant)
        elif participant is not None:  # several participants: filtered in the query, not after reading everyone's
            query = query.where(Participant.pseudonym.in_(sorted(set(participant))))
        if kind is not None:
            query = query.where(Trial.kind == kind)
        if condition is not None:
            query = query.where(Trial.condition == condition)
        return query.order_by(Participant.pseudonym, Trial.kind, Trial.condition, Trial.iteration, Trial.task)

    def trials(
        self,
        study: str,
        *,
        participant: str | Iterable[str] | None = None,
        kind: str | None = None,
        condition: str | None = None,
    ) -> pd.DataFrame:
        """One row per trial (columns :data:`TRIAL_COLUMNS`), optionally of one participant (or several), kind or
        condition."""
        with self._read() as session:
            rows = [
                (
                    t.id,
                    pseudonym,
                    t.kind,
                    t.condition,
                    t.iteration,
                    t.task,
                    t.goal_reached,
                    t.collided,
                    t.final_distance,
                    t.steps,
                    t.duration,
                    t.started_at,
                    t.ended_at,
                )
                for t, pseudonym in session.execute(self._trial_query(session, study, participant, kind, condition))
            ]
        return _frame(rows, TRIAL_COLUMNS, _TRIAL_TYPES)

    def tick_series(self, trial_id: int) -> TickSeries | None:
        """The tick series of one trial (None if it was recorded without one)."""
        with self._read() as session:
            row = session.get(TrialTicks, trial_id)
            return None if row is None else decode_ticks(row.data, trial_id=trial_id)

    def ticks(
        self,
        study: str,
        *,
        participant: str | Iterable[str] | None = None,
        kind: str | None = None,
        condition: str | None = None,
    ) -> pd.DataFrame:
        """One row per tick of every selected trial: the trial's key, ``tick`` (0, 1, ...) and :data:`TICK_COLUMNS`.

        ``participant``: one pseudonym or several (only their trials are read and decoded). A label column a trial
        did not record is NaN.
        """
        parts = []
        with self._read() as session:
            query = self._trial_query(session, study, participant, kind, condition)
            query = query.add_columns(TrialTicks.data).join(TrialTicks, TrialTicks.trial_id == Trial.id)
            for trial, pseudonym, data in session.execute(query):
                series = decode_ticks(data, trial_id=trial.id)
                n = len(series)
                part = {
                    "trial_id": np.full(n, trial.id),
                    "participant": [pseudonym] * n,
                    "kind": [trial.kind] * n,
                    "condition": [trial.condition] * n,
                    "iteration": np.full(n, trial.iteration),
                    "task": [trial.task] * n,
                    "tick": np.arange(n),
                }
                for name in TICK_COLUMNS:
                    values = getattr(series, name)
                    part[name] = np.full(n, np.nan) if values is None else values
                parts.append(pd.DataFrame(part))
        columns = TICK_KEY_COLUMNS + TICK_COLUMNS
        if not parts:
            return _frame([], columns, _TICK_TYPES)
        return _frame(pd.concat(parts, ignore_index=True), columns, _TICK_TYPES)

    # ------------------------------------------------------------ looking up events
    def latest_event(self, study: str, participant: str, kind: str) -> EventRecord | None:
        """The participant's last written event of ``kind``, or None: the highest id, the order the database took
        the events in whatever the clocks of the processes that wrote them. One query on the participant's events."""
        with self._read() as session:
            row = self._participant_row(session, study, participant)
            event = session.scalars(
                select(Event)
                .where(Event.participant_id == row.id, Event.kind == kind)
                .order_by(Event.id.desc())
                .limit(1)
            ).first()
        return None if event is None else EventRecord(participant, event.kind, event.time, event.payload)

    def event_participants(self, study: str, kind: str, field: str, value: str) -> list[str]:
        """The participants of ``study`` with an event of ``kind`` whose payload's ``field`` is the string ``value``,
        in name order. One query (the database compares the payloads)."""
        with self._read() as session:
            study_row = self._study_row(session, study)
            query = (
                select(Participant.pseudonym)
                .join(Event, Event.participant_id == Participant.id)
                .where(
                    Participant.study_id == study_row.id, Event.kind == kind, Event.payload[field].as_string() == value
                )
                .distinct()
                .order_by(Participant.pseudonym)
            )
            return list(session.scalars(query))

    def _participant_rows(self, study: str, table, order) -> list:
        with self._read() as session:
            study_row = self._study_row(session, study)
            query = (
                select(table, Participant.pseudonym)
                .join(Participant, table.participant_id == Participant.id)
                .where(Participant.study_id == study_row.id)
                .order_by(Participant.pseudonym, *order)
            )
            return list(session.execute(query))

    def embeddings(self, study: str) -> pd.DataFrame:
        """One row per embedding: participant, source, dimension and the vector ``w^(p)`` as a list of floats."""
        rows = [
            (pseudonym, e.source, len(e.vector), list(e.vector))
            for e, pseudonym in self._participant_rows(study, Embedding, (Embedding.source,))
        ]
        return _frame(rows, ("participant", "source", "dimension", "vector"), {"dimension": "int64"})

    def policies(self, study: str) -> pd.DataFrame:
        """One row per saved policy: participant, condition, iteration, path and SHA-256 of the weights file."""
        rows = [
            (pseudonym, p.condition, p.iteration, p.path, p.sha256)
            for p, pseudonym in self._participant_rows(study, Policy, (Policy.condition, Policy.iteration))
        ]
        return _frame(rows, ("participant", "condition", "iteration", "path", "sha256"), {"iteration": "int64"})

    def events(self, study: str) -> pd.DataFrame:
        """One row per event, in time order per participant: participant, time, kind and payload (JSON text)."""
        rows = [
            (pseudonym, e.time, e.kind, json.dumps(e.payload, sort_keys=True))
            for e, pseudonym in self._participant_rows(study, Event, (Event.time, Event.id))
        ]
        return _frame(rows, ("participant", "time", "kind", "payload"), {"time": "time"})

    def surveys(self, study: str) -> pd.DataFrame:
        """One row per questionnaire answer: participant, instrument, item, response (text) and value (number)."""
        rows = [
            (pseudonym, s.instrument, s.item, s.response, s.value)
            for s, pseudonym in self._participant_rows(
                study, SurveyAnswer, (SurveyAnswer.instrument, SurveyAnswer.item)
            )
        ]
        return _frame(rows, ("participant", "instrument", "item", "response", "value"), {"value": "float64"})

    def status(self, study: str) -> dict:
        """Counts of participants by status and group and of trials by kind (see ``export.status_summary``)."""
        return status_summary(self, study)
