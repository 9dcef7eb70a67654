"""Bad records and bad targets: a RecordError or StoreError that names the field, the value and what is right."""

import dataclasses
import math
from datetime import datetime, timedelta

import numpy as np
import pytest
from store_fixtures import START, STUDY, participant, study_record, trial

from mindmeld_lfd.errors import MindMeldError, RecordError, StoreError
from mindmeld_lfd.store import EmbeddingRecord, PolicyRecord, StudyStore, SurveyResponse, TickSeries


def _changed(record, **changes):
    return lambda: dataclasses.replace(record, **changes)


GOOD = trial("p01", 2)


@pytest.mark.parametrize(
    "make, message",
    [
        (
            _changed(GOOD, final_distance=math.nan),
            "TrialRecord.final_distance must be a finite number >= 0 (m), got nan",
        ),
        (_changed(GOOD, final_distance=-0.5), "TrialRecord.final_distance must be a finite number >= 0 (m), got -0.5"),
        (_changed(GOOD, condition="melded"), "TrialRecord.condition must be one of 'none', 'bc', 'dagger'"),
        (_changed(GOOD, iteration=-1), "TrialRecord.iteration must be an integer >= 0, got -1"),
        (_changed(GOOD, iteration=2.5), "TrialRecord.iteration must be an integer >= 0, got 2.5"),
        (_changed(GOOD, kind="practice"), "TrialRecord.kind must be one of 'calibration', 'demonstration'"),
        (_changed(GOOD, steps=True), "TrialRecord.steps must be an integer >= 0, got True"),
        (_changed(GOOD, duration=math.inf), "TrialRecord.duration must be a finite number >= 0 (s), got inf"),
        (_changed(GOOD, goal_reached=1), "TrialRecord.goal_reached must be True or False, got 1"),
        (_changed(GOOD, task=""), "TrialRecord.task must be a non-empty string"),
        (_changed(GOOD, started_at=datetime(2026, 3, 1)), "TrialRecord.started_at must be a timezone-aware datetime"),
        (
            _changed(GOOD, ended_at=START - timedelta(seconds=1)),
            "TrialRecord.ended_at must be not before started_at",
        ),
        (lambda: TickSeries(*[np.zeros(3)] * 5, np.zeros(4)), "TickSeries.wheel must be 3 values like TickSeries.time"),
        (
            lambda: TickSeries(np.arange(3.0), np.array([0, np.nan, 0]), *[np.zeros(3)] * 4),
            "TickSeries.x must be finite at every tick, got 'nan at tick 1'",
        ),
        (
            lambda: TickSeries(np.array([0.0, 0.2, 0.1]), *[np.zeros(3)] * 5),
            "TickSeries.time must be non-decreasing, got '0.1 s at tick 2'",
        ),
        (lambda: EmbeddingRecord("p01", "calibration", (1.0, math.nan)), "EmbeddingRecord.vector must be a non-empty"),
        (lambda: PolicyRecord("p01", "bc", 0, "w.pt", "abc"), "PolicyRecord.sha256 must be 64 lowercase hexadecimal"),
        (lambda: SurveyResponse("p01", "trust", "q1", math.nan), "SurveyResponse.response must be a finite number"),
        (
            lambda: study_record().__class__("s", "lfd", {}, 1),
            "StudyRecord.kind must be one of 'mindmeld', 'reciprocal'",
        ),
        (
            lambda: study_record().__class__("s", "mindmeld", {"a": math.nan}, 1),
            "StudyRecord.config must be plain JSON",
        ),
        (
            lambda: participant("p01").__class__("p01", "test", ("bc", "bc")),
            "ParticipantRecord.condition_order must be distinct conditions",
        ),
        (lambda: participant("p01").__class__("p01", "pilot"), "ParticipantRecord.group must be one of 'calibration'"),
    ],
)
def test_bad_fields_name_record_field_value_and_what_is_right(make, message):
    with pytest.raises(RecordError) as raised:
        make()
    assert str(raised.value).startswith(message), str(raised.value)
    assert isinstance(raised.value, MindMeldError)


@pytest.fixture
def store(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p01")])
        yield store


def test_writes_outside_the_protocol_are_refused_and_write_nothing(store):
    with pytest.raises(StoreError, match="'p01' of study 'study-a' is pending: begin_participant first"):
        store.record_trial(STUDY, trial("p01", 0))
    with pytest.raises(StoreError, match="no participant 'p99' in study 'study-a'; add_participants first"):
        store.record_trial(STUDY, trial("p99", 0))
    with pytest.raises(StoreError, match="no study 'elsewhere' in .*known studies: study-a"):
        store.trials("elsewhere")
    store.begin_participant(STUDY, "p01")
    store.mark_complete(STUDY, "p01")
    with pytest.raises(StoreError, match="'p01' of study 'study-a' is complete: nothing more is written for them$"):
        store.record_trial(STUDY, trial("p01", 0))
    with pytest.raises(StoreError, match="is complete; skip it"):
        store.begin_participant(STUDY, "p01")
    assert len(store.trials(STUDY)) == 0


def test_a_study_or_participant_is_not_redefined(store):
    assert store.add_study(study_record()).seed == 7  # the same study again: fine, the stored one
    with pytest.raises(StoreError, match="study 'study-a' is already in .* with seed 7, not 8"):
        store.add_study(dataclasses.replace(study_record(), seed=8))
    assert store.add_participants(STUDY, [participant("p01"), participant("p02")]) == 1
    changed = dataclasses.replace(participant("p03"), participant="p01", condition_order=("bc", "dagger"))
    with pytest.raises(StoreError, match="'p01' of study 'study-a' is stored with condition_order"):
        store.add_participants(STUDY, [participant("p04"), changed])
    assert store.participants(STUDY)["participant"].tolist() == ["p01", "p02"]  # p04 not added either


def test_targets_that_are_not_a_store(tmp_path, monkeypatch):
    text = tmp_path / "notes.db"
    text.write_text("these are my notes, not a database\n")
    with pytest.raises(
        StoreError, match=r"notes.db is not a SQLite database \(it starts with b'these ar'\)"
    ) as refused:
        StudyStore.open(text)
    assert "new path" not in str(refused.value)  # opening never creates: no such advice
    with pytest.raises(StoreError, match="give the study.db a study wrote, or a new path to create one"):
        StudyStore.create(text)
    assert text.read_text() == "these are my notes, not a database\n"  # untouched
    with pytest.raises(StoreError, match="is a folder; give the database file inside it, e.g. .*study.db"):
        StudyStore.open(tmp_path)
    with pytest.raises(StoreError, match="no study database at .*missing.db; a study run or `mindmeld-lfd serve"):
        StudyStore.open(tmp_path / "missing.db")
    assert not (tmp_path / "missing.db").exists()
    relative = tmp_path.relative_to(tmp_path.anchor) / "missing.db"  # sqlite:///tmp/...: relative, not /tmp/...
    monkeypatch.chdir(tmp_path)
    with pytest.raises(StoreError) as refused:
        StudyStore.open(f"sqlite:///{relative}")
    assert str(refused.value).startswith(
        f"no study database at {relative} (relative to the current folder: {tmp_path / relative}; in a URL an "
        f"absolute path takes four slashes, sqlite:////{relative} for /{relative}); a study run"
    )
    with pytest.raises(StoreError, match="unknown database dialect 'mongodb' in 'mongodb://me:\\*\\*\\*@host/db'"):
        StudyStore.open("mongodb://me:secret@host/db")
    with pytest.raises(StoreError, match="cannot read database URL"):
        StudyStore.open("://nothing")


def test_a_sqlite_database_of_another_program_is_refused(tmp_path):
    import sqlite3

    path = tmp_path / "other.db"
    with sqlite3.connect(path) as connection:
        connection.execute("CREATE TABLE recipes (name TEXT)")
    with pytest.raises(StoreError, match="is a database but not a mindmeld-lfd study store .*tables recipes"):
        StudyStore.create(path)
    with sqlite3.connect(path) as connection:
        tables = [row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
    assert tables == ["recipes"]


def test_memory_database_works_for_a_quick_look():
    with StudyStore.create("sqlite://") as store:
        store.add_study(study_record())
        assert store.studies() == [STUDY]
