"""Two processes on one database, as two servers are: the events one writes are found by the other
(``latest_event``, ``event_participants``), and a participant one of them runs is refused to the other with a
``ParticipantBusyError`` -- on SQLite and, where the ``postgres_url`` fixture gives one, PostgreSQL."""

from datetime import timedelta

import pytest
from store_fixtures import START, STUDY, participant, study_record, trial

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import EventRecord, ParticipantBusyError, StudyStore, SurveyResponse

LINK = "participant_link"


def _two_stores(target):
    """Two stores on ``target`` (two servers' own connections): participants p01, p02 of study-a, p01 of study-b."""
    first = StudyStore.create(target)
    first.add_study(study_record())
    first.add_study(study_record("study-b"))
    first.add_participants(STUDY, [participant("p01"), participant("p02")])
    first.add_participants("study-b", [participant("p01")])
    return first, StudyStore.open(target)


def _link(store, study, name, digest, seconds):
    store.record_event(study, EventRecord(name, LINK, START + timedelta(seconds=seconds), {"token_sha256": digest}))


def _check_event_lookups(target) -> None:
    a, b = _two_stores(target)
    with a, b:
        assert b.latest_event(STUDY, "p01", LINK) is None
        _link(a, STUDY, "p01", "aa" * 32, seconds=60)  # a's clock a minute ahead of b's
        _link(b, STUDY, "p01", "bb" * 32, seconds=0)  # written later, by b
        _link(a, STUDY, "p02", "cc" * 32, seconds=30)
        _link(a, "study-b", "p01", "dd" * 32, seconds=0)
        a.record_event(STUDY, EventRecord("p02", "pause", START, {"token_sha256": "ee" * 32}))
        for store in (a, b):
            latest = store.latest_event(STUDY, "p01", LINK)
            assert latest.payload == {"token_sha256": "bb" * 32} and latest.time == START  # last written, not latest
            assert store.latest_event(STUDY, "p02", LINK).payload == {"token_sha256": "cc" * 32}
            assert store.latest_event("study-b", "p01", LINK).payload == {"token_sha256": "dd" * 32}
            assert store.event_participants(STUDY, LINK, "token_sha256", "aa" * 32) == ["p01"]  # an old link too
            assert store.event_participants(STUDY, LINK, "token_sha256", "cc" * 32) == ["p02"]
            assert store.event_participants(STUDY, LINK, "token_sha256", "dd" * 32) == []  # another study's
            assert store.event_participants(STUDY, LINK, "token_sha256", "ee" * 32) == []  # another kind's
            assert store.event_participants(STUDY, LINK, "token_sha256", "ff" * 32) == []
            assert store.event_participants(STUDY, LINK, "other", "aa" * 32) == []
        with pytest.raises(StoreError, match="no participant 'p09'"):
            a.latest_event(STUDY, "p09", LINK)


def _check_busy(target) -> None:
    a, b = _two_stores(target)
    with a, b:
        a.begin_participant(STUDY, "p01")
        with pytest.raises(ParticipantBusyError, match="'p01' of study 'study-a' is already in progress"):
            b.begin_participant(STUDY, "p01")  # a runs them
        first = trial("p01", 0)
        a.record_trial(STUDY, first)
        with pytest.raises(ParticipantBusyError, match="is already recorded"):
            b.record_trial(STUDY, first)
        answer = SurveyResponse("p01", "tlx", "effort", 3)
        a.record_survey(STUDY, [answer])
        with pytest.raises(ParticipantBusyError, match="already answered 'tlx' item 'effort'"):
            b.record_survey(STUDY, [answer])
        a.mark_complete(STUDY, "p01")
        with pytest.raises(ParticipantBusyError, match="'p01' of study 'study-a' is complete: nothing more"):
            b.mark_complete(STUDY, "p01")
        with pytest.raises(ParticipantBusyError, match="is complete; skip it"):
            b.begin_participant(STUDY, "p01")
        # the store's other refusals are plain StoreErrors
        for refused, message in (
            (lambda: b.record_trial(STUDY, trial("p02", 0)), "'p02' of study 'study-a' is pending: begin_participant"),
            (lambda: b.record_trial(STUDY, trial("p09", 0)), "no participant 'p09'"),
            (lambda: b.trials("study-z"), "no study 'study-z'"),
        ):
            with pytest.raises(StoreError, match=message) as caught:
                refused()
            assert not isinstance(caught.value, ParticipantBusyError), caught.value
        b.begin_participant(STUDY, "p02")
        b.begin_participant(STUDY, "p02", reset=True)  # a cut-off participant restarted on purpose: no refusal
        assert len(a.trials(STUDY)) == 1 and a.participant(STUDY, "p02")[1] == "in_progress"


def test_one_processes_events_are_found_by_the_other_on_sqlite(tmp_path):
    _check_event_lookups(tmp_path / "study.db")


def test_a_participant_run_by_one_process_is_busy_for_the_other_on_sqlite(tmp_path):
    _check_busy(tmp_path / "study.db")


def test_one_processes_events_are_found_by_the_other_on_postgresql(postgres_url):
    _check_event_lookups(postgres_url)


def test_a_participant_run_by_one_process_is_busy_for_the_other_on_postgresql(postgres_url):
    _check_busy(postgres_url)
