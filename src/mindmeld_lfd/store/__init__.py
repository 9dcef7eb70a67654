"""The study store: the one place study data lives (SQLite by default, any SQLAlchemy URL), and its export.

Typical use by a study runner::

    store = StudyStore.create(out / "study.db")
    store.add_study(StudyRecord("mindmeld-study", "mindmeld", config, seed))
    store.add_participants("mindmeld-study", participants)
    for p in participants:
        if p.participant in store.completed_participants("mindmeld-study"):
            continue
        store.begin_participant("mindmeld-study", p.participant, reset=True)
        ...
        store.record_trial("mindmeld-study", TrialRecord(...))   # one transaction per trial
        store.mark_complete("mindmeld-study", p.participant)

Schema, guarantees and PostgreSQL: ``docs/store.md``.
"""

from mindmeld_lfd.errors import ParticipantBusyError
from mindmeld_lfd.store.engine import current_revision, head_revision
from mindmeld_lfd.store.export import export_study, status_summary
from mindmeld_lfd.store.records import (
    CONDITIONS,
    GROUPS,
    STUDY_KINDS,
    TICK_COLUMNS,
    TRIAL_KINDS,
    EmbeddingRecord,
    EventRecord,
    ParticipantRecord,
    PolicyRecord,
    StudyRecord,
    SurveyResponse,
    TickSeries,
    TrialRecord,
)
from mindmeld_lfd.store.store import StudyStore

__all__ = [
    "CONDITIONS",
    "GROUPS",
    "STUDY_KINDS",
    "TICK_COLUMNS",
    "TRIAL_KINDS",
    "EmbeddingRecord",
    "EventRecord",
    "ParticipantBusyError",
    "ParticipantRecord",
    "PolicyRecord",
    "StudyRecord",
    "StudyStore",
    "SurveyResponse",
    "TickSeries",
    "TrialRecord",
    "current_revision",
    "export_study",
    "head_revision",
    "status_summary",
]
