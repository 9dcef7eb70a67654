"""``status_summary``'s ``by_condition``: how a between-subjects study's participants are spread over its
conditions (the stored ``condition_order`` as it is), by status, with how many of each are bots."""

import json

from store_fixtures import study_record

from mindmeld_lfd.cli import main
from mindmeld_lfd.store import ParticipantRecord, StudyRecord, StudyStore, status_summary

RECIPROCAL = "reciprocal-study"
# participant -> (stored condition, status, synthetic): the Reciprocal study's one feedback condition each
RECIPROCAL_PEOPLE = {
    "p001": ("cooperative", "complete", False),
    "p002": ("cooperative", "complete", False),
    "p003": ("cooperative", "in_progress", True),
    "p004": ("adversarial", "pending", False),
    "p005": ("adversarial", "in_progress", False),
    "p006": ("adversarial", "complete", False),
    "p007": ("adversarial", "pending", True),
    "p008": ("no_feedback", "pending", False),
    "p009": ("no_feedback", "complete", True),
}


def _set_status(store: StudyStore, study: str, name: str, status: str) -> None:
    if status in ("in_progress", "complete"):
        store.begin_participant(study, name)
    if status == "complete":
        store.mark_complete(study, name)


def _reciprocal_store(path) -> StudyStore:
    store = StudyStore.create(path)
    store.add_study(StudyRecord(RECIPROCAL, "reciprocal", {}, 0))
    store.add_participants(
        RECIPROCAL,
        [ParticipantRecord(n, "test", (c,), synthetic=bot) for n, (c, _, bot) in RECIPROCAL_PEOPLE.items()],
    )
    for name, (_, status, _) in RECIPROCAL_PEOPLE.items():
        _set_status(store, RECIPROCAL, name, status)
    return store


def test_the_reciprocal_conditions_are_counted_by_status_and_bots(tmp_path):
    with _reciprocal_store(tmp_path / "study.db") as store:
        participants = status_summary(store, RECIPROCAL)["participants"]
    assert list(participants["by_condition"]) == ["adversarial", "cooperative", "no_feedback"]  # sorted
    assert participants["by_condition"] == {
        "adversarial": {"pending": 2, "in_progress": 1, "complete": 1, "synthetic": 1},
        "cooperative": {"pending": 0, "in_progress": 1, "complete": 2, "synthetic": 1},
        "no_feedback": {"pending": 1, "in_progress": 0, "complete": 1, "synthetic": 1},
    }
    # the keys that were there before are as they were
    assert (participants["total"], participants["synthetic"]) == (9, 3)
    assert (participants["pending"], participants["in_progress"], participants["complete"]) == (3, 2, 4)
    assert participants["by_group"]["test"] == {"pending": 3, "in_progress": 2, "complete": 4}


def test_mindmeld_orders_are_keys_as_stored_and_the_calibration_group_is_none(tmp_path):
    study = study_record().name
    people = [
        (ParticipantRecord("c01", "calibration"), "complete"),
        (ParticipantRecord("c02", "calibration", synthetic=True), "pending"),
        (ParticipantRecord("c03", "calibration"), "in_progress"),
        (ParticipantRecord("t01", "test", ("dagger", "bc", "mindmeld")), "complete"),
        (ParticipantRecord("t02", "test", ("bc", "mindmeld", "dagger"), synthetic=True), "in_progress"),
        (ParticipantRecord("t03", "test", ("dagger", "bc", "mindmeld")), "pending"),
        (ParticipantRecord("t04", "test", ("dagger", "bc", "mindmeld"), synthetic=True), "complete"),
    ]
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(study, [record for record, _ in people])
        for record, status in people:
            _set_status(store, study, record.participant, status)
        by_condition = status_summary(store, study)["participants"]["by_condition"]
    assert list(by_condition) == ["bc,mindmeld,dagger", "dagger,bc,mindmeld", "none"]  # no order: last
    assert by_condition == {
        "bc,mindmeld,dagger": {"pending": 0, "in_progress": 1, "complete": 0, "synthetic": 1},
        "dagger,bc,mindmeld": {"pending": 1, "in_progress": 0, "complete": 2, "synthetic": 1},
        "none": {"pending": 1, "in_progress": 1, "complete": 1, "synthetic": 1},
    }


def test_a_study_with_nobody_yet_has_no_conditions(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        assert status_summary(store, study_record().name)["participants"]["by_condition"] == {}


def test_study_status_prints_by_condition(tmp_path, capsys):
    _reciprocal_store(tmp_path / "study.db").close()
    assert main(["study", "status", "--db", str(tmp_path / "study.db")]) == 0
    printed = json.loads(capsys.readouterr().out)["participants"]["by_condition"]
    assert printed["cooperative"] == {"pending": 0, "in_progress": 1, "complete": 2, "synthetic": 1}
    assert sum(counts["pending"] + counts["in_progress"] + counts["complete"] for counts in printed.values()) == 9


# participant -> the rounds of its current run; p005 finished 5 rounds of a run that was reset before these 2
RECIPROCAL_ROUNDS = {"p001": 3, "p002": 4, "p003": 1, "p005": 2, "p006": 4, "p009": 3}


def _round(name: str, k: int):
    from datetime import UTC, datetime

    from mindmeld_lfd.store import EventRecord
    from mindmeld_lfd.store.rounds import ROUND_EVENT

    return EventRecord(name, ROUND_EVENT, datetime.now(UTC), {"round": k, "epsilon_over_under": 0.1 * k})


def _reciprocal_store_with_rounds(path) -> StudyStore:
    store = _reciprocal_store(path)
    for k in range(1, 6):
        store.record_event(RECIPROCAL, _round("p005", k))
    store.begin_participant(RECIPROCAL, "p005", reset=True)  # in progress: cut off, begun again; its events stay
    for name, n in RECIPROCAL_ROUNDS.items():
        for k in range(1, n + 1):
            store.record_event(RECIPROCAL, _round(name, k))
    return store


def test_a_reciprocal_study_s_status_counts_its_rounds_and_has_only_the_test_group(tmp_path, capsys):
    """Its trials were all zeros and its by_group listed a calibration group it cannot have; its work is rounds."""
    with _reciprocal_store_with_rounds(tmp_path / "study.db") as store:
        summary = status_summary(store, RECIPROCAL)
    assert summary["rounds"] == {
        "adversarial": {"participants": 2, "rounds": 2 + 4, "last_round": 4},  # p005's reset run of 5 left out
        "cooperative": {"participants": 3, "rounds": 3 + 4 + 1, "last_round": 4},
        "no_feedback": {"participants": 1, "rounds": 3, "last_round": 3},
    }
    assert summary["participants"]["by_group"] == {"test": {"pending": 3, "in_progress": 2, "complete": 4}}
    assert main(["study", "status", "--db", str(tmp_path / "study.db")]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["rounds"] == summary["rounds"] and list(printed["participants"]["by_group"]) == ["test"]


def test_a_reciprocal_study_before_its_first_round_lists_each_condition_with_none(tmp_path):
    with _reciprocal_store(tmp_path / "study.db") as store:
        rounds = status_summary(store, RECIPROCAL)["rounds"]
    assert rounds == {c: {"participants": 0, "rounds": 0, "last_round": None}
                      for c in ("adversarial", "cooperative", "no_feedback")}  # fmt: skip


def test_by_group_lists_the_groups_someone_is_in_and_a_mindmeld_study_has_no_rounds(tmp_path):
    """A calibration-protocol study (calibration people only) has no test group; a study with nobody, no group."""
    study = study_record().name
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        assert status_summary(store, study)["participants"]["by_group"] == {}
        store.add_participants(
            study, [ParticipantRecord("c01", "calibration"), ParticipantRecord("c02", "calibration")]
        )
        _set_status(store, study, "c01", "complete")
        summary = status_summary(store, study)
    assert summary["participants"]["by_group"] == {"calibration": {"pending": 1, "in_progress": 0, "complete": 1}}
    assert "rounds" not in summary
