"""Everything written to the study store reads back exactly: floats bit for bit, times to the microsecond."""

import hashlib
import json
import math
from datetime import datetime, timedelta, timezone

import numpy as np
import pandas as pd
import pytest
from store_fixtures import CONFIG, START, STUDY, participant, same_ticks, study_record, trial

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.provenance import software_versions
from mindmeld_lfd.store import (
    EmbeddingRecord,
    EventRecord,
    PolicyRecord,
    StudyStore,
    SurveyResponse,
    TickSeries,
)


@pytest.fixture
def store(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p01"), participant("p02"), participant("c01", "calibration")])
        store.begin_participant(STUDY, "p01")
        yield store


def test_sqlite_runs_in_wal_mode_with_foreign_keys_and_full_sync(store):
    with store.engine.connect() as connection:
        assert connection.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert connection.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        assert connection.exec_driver_sql("PRAGMA busy_timeout").scalar() == 60000
        assert connection.exec_driver_sql("PRAGMA synchronous").scalar() == 2  # FULL


def test_study_and_participants_round_trip(store, tmp_path):
    stored = store.study(STUDY)
    assert (stored.name, stored.kind, stored.config, stored.seed) == (STUDY, "mindmeld", CONFIG, 7)
    assert stored.code_version and stored.created_at.tzinfo is not None
    assert store.studies() == [STUDY]
    record, status = store.participant(STUDY, "p02")
    assert record == participant("p02") and status == "pending"
    assert record.true_style["gain"] == 0.1 + 3 / 3  # a float through JSON, exact
    frame = store.participants(STUDY)
    assert list(frame["participant"]) == ["c01", "p01", "p02"]
    assert list(frame["group"]) == ["calibration", "test", "test"]
    assert list(frame["condition_order"]) == ["", "dagger,mindmeld,bc", "dagger,mindmeld,bc"]
    assert list(frame["status"]) == ["pending", "in_progress", "pending"]
    assert json.loads(frame["true_style"][1]) == participant("p01").true_style
    # Reopened from the file, the same.
    with StudyStore.open(tmp_path / "study.db") as again:
        assert again.participant(STUDY, "p02") == (record, status)


def test_trial_and_its_ticks_round_trip_exactly(store):
    written = [trial("p01", i) for i in range(3)]
    ids = [store.record_trial(STUDY, t) for t in written]
    frame = store.trials(STUDY)
    assert list(frame["trial_id"]) == ids
    for row, t in zip(frame.itertuples(), written):
        assert (row.participant, row.kind, row.condition, row.iteration, row.task) == (
            "p01",
            "evaluation",
            "dagger",
            t.iteration,
            "test_1",
        )
        assert row.final_distance == t.final_distance  # exact, e.g. 2/7 + 1/3
        assert row.duration == t.duration and row.steps == 60
        assert (row.goal_reached, row.collided) == (t.goal_reached, t.collided)
        assert row.started_at.to_pydatetime() == t.started_at and row.ended_at.to_pydatetime() == t.ended_at
    assert frame["final_distance"].tolist() == [1 / 3, 1 / 7 + 1 / 3, 2 / 7 + 1 / 3]
    for trial_id, t in zip(ids, written):
        back = store.tick_series(trial_id)
        assert same_ticks(back, t.ticks)
        assert np.isnan(back.optimal[0]) and not np.isnan(back.optimal[1])
    long = store.ticks(STUDY)
    assert len(long) == 180 and list(long["tick"][:3]) == [0, 1, 2]
    first = long[long["trial_id"] == ids[1]]
    assert np.array_equal(first["wheel"].to_numpy(), written[1].ticks.wheel)
    assert np.array_equal(first["optimal"].to_numpy(), written[1].ticks.optimal, equal_nan=True)


def test_times_in_any_zone_come_back_as_the_same_instant_in_utc(store):
    berlin = timezone(timedelta(hours=2))
    local = datetime(2026, 6, 1, 11, 30, 0, 5, tzinfo=berlin)
    store.record_event(STUDY, EventRecord("p01", "pause", local, {}))
    back = store.events(STUDY).set_index("kind").loc["pause", "time"].to_pydatetime()
    assert back == local and back.utcoffset() == timedelta(0) and back.hour == 9


def test_ticks_without_labels_and_trials_without_ticks(store):
    n = 5
    kinematics = TickSeries(*(np.arange(n, dtype=float) * k for k in (0.1, 1.0, 2.0, 3.0, 4.0, 5.0)))
    with_ticks = trial("p01", 0, kind="demonstration", condition="none")
    t1 = store.record_trial(STUDY, type(with_ticks)(**{**with_ticks.__dict__, "steps": n, "ticks": kinematics}))
    t2 = store.record_trial(STUDY, type(with_ticks)(**{**with_ticks.__dict__, "task": "other", "ticks": None}))
    back = store.tick_series(t1)
    assert back.label is None and back.optimal is None and back.corrected is None
    assert back.speed.tolist() == [0.0, 4.0, 8.0, 12.0, 16.0]
    assert store.tick_series(t2) is None
    long = store.ticks(STUDY)
    assert len(long) == n and long["label"].isna().all()  # the trial without ticks has no rows


def test_embeddings_policies_events_surveys_round_trip(store, tmp_path):
    vector = (math.pi, -1 / 3, 1e-300, 12345.678901234567)
    store.record_embedding(STUDY, EmbeddingRecord("p01", "calibration", vector))
    store.record_embedding(STUDY, EmbeddingRecord("p01", "round 1", np.array([0.25, -0.75])))
    weights = tmp_path / "policy_dagger_03.pt"
    weights.write_bytes(b"not really torch, but bytes with a hash")
    policy = PolicyRecord.from_file("p01", "dagger", 3, weights)
    assert policy.sha256 == hashlib.sha256(weights.read_bytes()).hexdigest()
    store.record_policy(STUDY, policy)
    event_time = START + timedelta(microseconds=987654)
    store.record_event(STUDY, EventRecord("p01", "feedback", event_time, {"text": "turn more", "gain": 0.1 + 0.2}))
    store.record_survey(
        STUDY,
        [SurveyResponse("p01", "trust", "q1", 5), SurveyResponse("p01", "trust", "q2", "it drove well")],
    )

    embeddings = store.embeddings(STUDY)
    assert list(embeddings["source"]) == ["calibration", "round 1"]
    assert tuple(embeddings["vector"][0]) == vector and list(embeddings["dimension"]) == [4, 2]
    policies = store.policies(STUDY)
    assert policies.iloc[0].tolist() == ["p01", "dagger", 3, str(weights), policy.sha256]
    events = store.events(STUDY)
    assert list(events["kind"]) == ["feedback", "begin"]  # in time order; begin_participant logs itself (now)
    feedback = events.iloc[0]
    assert feedback["time"].to_pydatetime() == event_time
    assert json.loads(feedback["payload"]) == {"text": "turn more", "gain": 0.1 + 0.2}
    # the begin event names the software this participant's data is computed with
    assert json.loads(events.iloc[1]["payload"]) == {"reset": False, "software": software_versions()}
    surveys = store.surveys(STUDY)
    assert surveys["response"].tolist() == ["5", "it drove well"]
    assert surveys["value"].iloc[0] == 5.0 and math.isnan(surveys["value"].iloc[1])


def test_each_embedding_policy_and_survey_item_is_stored_once(store):
    store.record_embedding(STUDY, EmbeddingRecord("p01", "calibration", (1.0, 2.0)))
    with pytest.raises(StoreError, match="embedding from 'calibration' of participant 'p01'.*already stored"):
        store.record_embedding(STUDY, EmbeddingRecord("p01", "calibration", (3.0, 4.0)))
    assert store.embeddings(STUDY)["vector"].tolist() == [[1.0, 2.0]]
    answers = [SurveyResponse("p01", "trust", "q1", 3), SurveyResponse("p01", "trust", "q1", 4)]
    with pytest.raises(StoreError, match="already answered 'trust' item 'q1'; nothing of this survey was written"):
        store.record_survey(STUDY, answers)
    assert len(store.surveys(STUDY)) == 0  # the first answer went with the second


def test_frames_have_their_columns_when_empty(store):
    assert list(store.trials(STUDY).columns)[:4] == ["trial_id", "participant", "kind", "condition"]
    assert len(store.ticks(STUDY).columns) == 7 + 9
    for frame in (store.embeddings(STUDY), store.policies(STUDY), store.surveys(STUDY)):
        assert len(frame) == 0 and "participant" in frame.columns
    with pytest.raises(StoreError, match="kind='evaluaton' is not one of calibration, demonstration"):
        store.trials(STUDY, kind="evaluaton")


def test_filters_select_trials(store):
    store.begin_participant(STUDY, "p02")
    for name in ("p01", "p02"):
        for i, condition in enumerate(("bc", "dagger", "bc")):
            store.record_trial(STUDY, trial(name, i, condition=condition))
    assert len(store.trials(STUDY)) == 6
    assert len(store.trials(STUDY, participant="p02")) == 3
    assert store.trials(STUDY, condition="bc")["iteration"].tolist() == [0, 2, 0, 2]
    assert len(store.ticks(STUDY, participant="p01", condition="dagger")) == 60


def test_ticks_of_several_participants_are_their_rows_of_the_whole_frame(store):
    for name in ("p02", "c01"):
        store.begin_participant(STUDY, name)
    ids = {name: store.record_trial(STUDY, trial(name, 0)) for name in ("p01", "p02", "c01")}
    whole = store.ticks(STUDY)
    assert len(whole) == 3 * 60
    for chosen in (["p01", "c01"], ("p02",), {"c01"}):
        some = store.ticks(STUDY, participant=chosen)
        expected = whole[whole["participant"].isin(list(chosen))].reset_index(drop=True)
        assert set(some["trial_id"]) == {ids[name] for name in chosen}
        pd.testing.assert_frame_equal(some.reset_index(drop=True), expected)
    assert store.ticks(STUDY, participant=[]).empty and list(store.ticks(STUDY, participant=[]).columns) == list(
        whole.columns
    )
    assert len(store.ticks(STUDY, participant="p02")) == 60
