"""A trial is written whole or not at all, and a resumed runner neither loses nor duplicates a trial."""

import sqlite3

import pytest
from store_fixtures import STUDY, participant, same_ticks, study_record, trial

import mindmeld_lfd.store.store as store_module
from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import EmbeddingRecord, StudyStore, SurveyResponse


@pytest.fixture
def store(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p01"), participant("p02")])
        store.begin_participant(STUDY, "p01")
        yield store


def _rows(path, table):
    with sqlite3.connect(path) as connection:
        return connection.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]


def test_a_failure_between_trial_and_ticks_leaves_nothing_of_the_trial(store, tmp_path, monkeypatch):
    store.record_trial(STUDY, trial("p01", 0))

    def broken(ticks):
        raise OSError("disk full while encoding the ticks")

    # The trial row is already flushed (it has its id) when the ticks are encoded: a real middle of the write.
    monkeypatch.setattr(store_module, "encode_ticks", broken)
    with pytest.raises(OSError, match="disk full"):
        store.record_trial(STUDY, trial("p01", 1))
    monkeypatch.undo()
    path = tmp_path / "study.db"
    assert _rows(path, "trials") == 1 and _rows(path, "trial_ticks") == 1  # read by another connection
    assert store.trials(STUDY)["iteration"].tolist() == [0]
    # The trial that failed can be written again: nothing half-there blocks it.
    store.record_trial(STUDY, trial("p01", 1))
    assert _rows(path, "trials") == 2 and _rows(path, "trial_ticks") == 2


def test_a_trial_is_recorded_once(store):
    store.record_trial(STUDY, trial("p01", 4))
    with pytest.raises(StoreError, match=r"trial \{'kind': 'evaluation', .*'iteration': 4.*already recorded"):
        store.record_trial(STUDY, trial("p01", 4))
    assert len(store.trials(STUDY)) == 1
    # The same key for another condition or participant is another trial.
    store.record_trial(STUDY, trial("p01", 4, condition="bc"))
    store.begin_participant(STUDY, "p02")
    store.record_trial(STUDY, trial("p02", 4))
    assert len(store.trials(STUDY)) == 3


def test_the_unique_key_holds_in_the_database_itself(store, tmp_path):
    store.record_trial(STUDY, trial("p01", 0))
    with sqlite3.connect(tmp_path / "study.db") as connection, pytest.raises(sqlite3.IntegrityError, match="UNIQUE"):
        connection.execute(
            "INSERT INTO trials (participant_id, kind, condition, iteration, task, goal_reached, collided, "
            "final_distance, steps, duration, started_at, ended_at) SELECT participant_id, kind, condition, "
            "iteration, task, goal_reached, collided, final_distance, steps, duration, started_at, ended_at "
            "FROM trials"
        )


def test_a_cut_off_participant_restarts_clean_and_keeps_its_history(store):
    for i in range(3):
        store.record_trial(STUDY, trial("p01", i))
    store.record_embedding(STUDY, EmbeddingRecord("p01", "calibration", (0.5, -0.5)))
    store.record_survey(STUDY, [SurveyResponse("p01", "trust", "q1", 4)])
    store.begin_participant(STUDY, "p02")
    store.record_trial(STUDY, trial("p02", 0))
    # The process running p01 dies here. A rerun finds p01 in progress: refused without reset ...
    with pytest.raises(StoreError, match="already in progress .*begin_participant\\(..., reset=True\\)"):
        store.begin_participant(STUDY, "p01")
    assert len(store.trials(STUDY, participant="p01")) == 3
    # ... and with reset, p01's data is gone, p02's untouched, and the rerun writes each trial once.
    store.begin_participant(STUDY, "p01", reset=True)
    assert len(store.trials(STUDY, participant="p01")) == 0
    assert len(store.ticks(STUDY, participant="p01")) == 0
    assert len(store.embeddings(STUDY)) == 0 and len(store.surveys(STUDY)) == 0
    assert len(store.trials(STUDY, participant="p02")) == 1
    ids = [store.record_trial(STUDY, trial("p01", i)) for i in range(3)]
    assert same_ticks(store.tick_series(ids[2]), trial("p01", 2).ticks)
    store.mark_complete(STUDY, "p01")
    assert store.completed_participants(STUDY) == ["p01"]
    events = store.events(STUDY)
    assert events[events["participant"] == "p01"]["kind"].tolist() == ["begin", "begin", "complete"]
    assert '"reset": true' in events["payload"].iloc[1]


def test_reset_participant_counts_what_it_deletes_and_protects_complete_ones(store):
    for i in range(2):
        store.record_trial(STUDY, trial("p01", i))
    store.mark_complete(STUDY, "p01")
    with pytest.raises(StoreError, match="is complete; reset_participant\\(..., force=True\\)"):
        store.reset_participant(STUDY, "p01")
    assert len(store.trials(STUDY)) == 2
    deleted = store.reset_participant(STUDY, "p01", force=True)
    assert deleted == {"trial_ticks": 2, "trials": 2, "embeddings": 0, "policies": 0, "survey_responses": 0}
    assert store.participant(STUDY, "p01")[1] == "pending"
    assert store.completed_participants(STUDY) == []


def test_a_snapshot_does_not_see_later_writes(store, tmp_path):
    store.record_trial(STUDY, trial("p01", 0))
    with StudyStore.open(tmp_path / "study.db") as other, store.snapshot():
        assert len(store.trials(STUDY)) == 1
        other.record_trial(STUDY, trial("p01", 1))  # another process commits meanwhile (WAL: no wait)
        assert len(store.trials(STUDY)) == 1
        assert len(store.ticks(STUDY)) == 60
    assert len(store.trials(STUDY)) == 2


def test_a_snapshot_is_its_threads_alone_other_threads_read_the_database_as_it_is(store):
    """The server's listing reads in a snapshot on one worker thread while the participants' sessions read and write
    the same store on others: those must neither join the snapshot (a stale view, and one session used by two
    threads at once: PostgreSQL's 'closed transaction' errors that closed sessions with 1011) nor wait for it."""
    import threading

    store.record_trial(STUDY, trial("p01", 0))
    inside, release, seen = threading.Event(), threading.Event(), {}

    def listing():
        with store.snapshot():
            seen["before"] = len(store.trials(STUDY))
            inside.set()
            release.wait(10)
            seen["inside, after the other thread's write"] = len(store.trials(STUDY))

    thread = threading.Thread(target=listing)
    thread.start()
    assert inside.wait(10)
    store.record_trial(STUDY, trial("p01", 1))  # this thread writes while the other's snapshot is open
    assert len(store.trials(STUDY)) == 2  # ... and reads what it wrote, not the other thread's snapshot
    release.set()
    thread.join(10)
    assert seen == {"before": 1, "inside, after the other thread's write": 1}


def test_a_participant_resumed_under_other_software_gets_one_software_event(store, monkeypatch):
    import json

    from mindmeld_lfd.provenance import software_versions

    assert store.note_software(STUDY, "p01") == []  # the same process that began them: nothing to log
    assert store.note_software(STUDY, "p02") == []  # never begun: their begin will say
    upgraded = {**software_versions(), "torch": "9.9.9"}
    monkeypatch.setattr(store_module, "software_versions", lambda: upgraded)
    assert store.note_software(STUDY, "p01") == [f"torch {software_versions()['torch']} -> 9.9.9"]
    assert store.note_software(STUDY, "p01") == []  # the latest record is now the upgrade's
    events = store.events(STUDY)
    logged = events[events["kind"] == "software"]
    assert logged["participant"].tolist() == ["p01"] and json.loads(logged["payload"].iloc[0]) == {"software": upgraded}
    monkeypatch.setattr(store_module, "software_versions", lambda: {})  # a begin with nothing recorded
    store.begin_participant(STUDY, "p02")
    monkeypatch.setattr(store_module, "software_versions", lambda: upgraded)
    assert store.note_software(STUDY, "p02") == ["versions before not recorded"]
