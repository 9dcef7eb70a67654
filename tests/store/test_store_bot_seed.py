"""The seed of a bot's synthetic population (``mindmeld-lfd bot --seed``) is recorded with the synthetic flag, in the
same transaction (a ``synthetic`` event's ``population_seed``); a take-over with another seed is refused and changes
nothing; a take-over and its new link are one transaction (``StudyStore.hand_to_bot``)."""

import json
import threading
import time
from datetime import UTC, datetime

import pytest
from store_fixtures import STUDY, study_record

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import EventRecord, ParticipantRecord, StudyStore


def _add(store: StudyStore):
    """The study app's ``add``: participants with no true style (people and bots alike)."""
    return lambda names: store.add_participants(STUDY, [ParticipantRecord(n, "test") for n in names])


def _synthetic_payloads(store: StudyStore) -> list[tuple[str, dict]]:
    events = store.events(STUDY)
    rows = events[events["kind"] == "synthetic"]
    return [(p, json.loads(payload)) for p, payload in zip(rows["participant"], rows["payload"], strict=True)]


def _link(store: StudyStore, participant: str, digest: str = "ab"):
    """What ``TokenRegistry.issue`` writes: a ``participant_link`` event; returns ``digest`` (the 'token')."""

    def link():
        store.record_event(
            STUDY, EventRecord(participant, "participant_link", datetime.now(UTC), {"token_sha256": digest})
        )
        return digest

    return link


@pytest.fixture(params=["sqlite", "postgresql"])
def database(request, tmp_path):
    if request.param == "sqlite":
        return str(tmp_path / "study.db")
    return request.getfixturevalue("postgres_url")


@pytest.fixture
def store(database):
    with StudyStore.create(database) as store:
        store.add_study(study_record())
        yield store


def test_enrolled_bots_record_their_seed_and_people_or_seedless_bots_none(store):
    assert store.enrol(STUDY, 2, _add(store), synthetic=True, population_seed=7) == ["p001", "p002"]
    assert store.enrol(STUDY, 1, _add(store)) == ["p003"]  # a person
    assert store.enrol(STUDY, 1, _add(store), synthetic=True) == ["p004"]  # a bot of a client that sends no seed
    assert {p: store.population_seed(STUDY, p) for p in ("p001", "p002", "p003", "p004")} == {
        "p001": 7,
        "p002": 7,
        "p003": None,
        "p004": None,
    }
    assert _synthetic_payloads(store) == [("p001", {"population_seed": 7}), ("p002", {"population_seed": 7})]
    # the largest seed `bot --seed` takes, and 0, are seeds
    assert store.enrol(STUDY, 1, _add(store), synthetic=True, population_seed=2**32 - 1) == ["p005"]
    assert store.enrol(STUDY, 1, _add(store), synthetic=True, population_seed=0) == ["p006"]
    assert (store.population_seed(STUDY, "p005"), store.population_seed(STUDY, "p006")) == (2**32 - 1, 0)
    before = (store.participants(STUDY).to_dict(), store.events(STUDY).to_dict())
    for seed in (-1, 2**32, True, "3", 1.0):
        with pytest.raises(StoreError, match="a population seed is a whole number in 0..4294967295"):
            store.enrol(STUDY, 1, _add(store), synthetic=True, population_seed=seed)
    with pytest.raises(StoreError, match="population_seed is a bot's: it needs synthetic=True"):
        store.enrol(STUDY, 1, _add(store), population_seed=3)
    assert (store.participants(STUDY).to_dict(), store.events(STUDY).to_dict()) == before  # nobody added


def test_a_take_over_records_the_seed_once_and_refuses_another_changing_nothing(store):
    store.enrol(STUDY, 1, _add(store))  # p001: a person of the experimenter page, not begun
    store.enrol(STUDY, 1, _add(store), synthetic=True)  # p002: a bot stored before seeds were recorded
    store.mark_synthetic(STUDY, "p001", population_seed=5)
    store.mark_synthetic(STUDY, "p002", population_seed=2)  # none recorded: this one is
    assert store.participant(STUDY, "p001")[0].synthetic
    assert (store.population_seed(STUDY, "p001"), store.population_seed(STUDY, "p002")) == (5, 2)
    assert _synthetic_payloads(store) == [("p001", {"population_seed": 5}), ("p002", {"population_seed": 2})]
    store.mark_synthetic(STUDY, "p001", population_seed=5)  # the same seed again: nothing more written
    store.mark_synthetic(STUDY, "p001")  # no seed given (an older client): not checked, nothing written
    assert len(store.events(STUDY)) == 2
    before = (store.participants(STUDY).to_dict(), store.events(STUDY).to_dict())
    with pytest.raises(StoreError) as refused:
        store.mark_synthetic(STUDY, "p001", population_seed=6)
    assert str(refused.value) == (
        "participant 'p001' is the bot of population seed 5, not 6 (its labels would mix two synthetic people): "
        "rerun bot --resume with --seed 5; nothing was changed"
    )
    with pytest.raises(StoreError, match="population seed 2, not 0 .*--seed 2"):
        store.mark_synthetic(STUDY, "p002", population_seed=0)
    assert (store.participants(STUDY).to_dict(), store.events(STUDY).to_dict()) == before
    assert store.population_seed(STUDY, "p001") == 5
    # a person who has begun stays a person, whatever the seed
    store.enrol(STUDY, 1, _add(store))
    store.begin_participant(STUDY, "p003")
    with pytest.raises(StoreError, match=r"'p003' .* is a person who has begun \(in_progress\)"):
        store.mark_synthetic(STUDY, "p003", population_seed=5)
    assert not store.participant(STUDY, "p003")[0].synthetic and store.population_seed(STUDY, "p003") is None


def test_a_take_over_and_its_link_are_one_transaction(store):
    store.enrol(STUDY, 2, _add(store))  # p001, p002: people, not begun

    def failing_link():
        _link(store, "p001")()  # the link event is written, then the link fails
        raise RuntimeError("the link could not be made")

    with pytest.raises(RuntimeError, match="could not be made"):
        store.hand_to_bot(STUDY, "p001", failing_link, population_seed=4)
    assert not store.participant(STUDY, "p001")[0].synthetic  # not marked without its link
    assert store.events(STUDY).empty and store.population_seed(STUDY, "p001") is None

    seen = []

    def link():
        seen.append(store.participant(STUDY, "p001")[0].synthetic)  # reads inside join the transaction
        return _link(store, "p001", "cd")()

    assert store.hand_to_bot(STUDY, "p001", link, population_seed=4) == "cd"
    assert seen == [True] and store.population_seed(STUDY, "p001") == 4
    events = store.events(STUDY)
    assert events["kind"].tolist() == ["synthetic", "participant_link"]
    assert json.loads(events["payload"].iloc[1]) == {"token_sha256": "cd"}

    def never():
        raise AssertionError("a refused take-over makes no link")

    with pytest.raises(StoreError, match="population seed 4, not 9"):
        store.hand_to_bot(STUDY, "p001", never, population_seed=9)
    assert len(store.events(STUDY)) == 2
    assert store.hand_to_bot(STUDY, "p001", _link(store, "p001", "ef"), population_seed=4) == "ef"  # the same seed
    assert store.events(STUDY)["kind"].tolist() == ["synthetic", "participant_link", "participant_link"]


def test_two_servers_taking_over_one_person_at_once_record_one_seed(store, database):
    """Two servers on one database hand the same person to bots of two seeds at once: the second waits for the
    first's transaction (SQLite's write lock; PostgreSQL's row lock), then is refused; one seed is recorded."""
    store.enrol(STUDY, 1, _add(store))  # p001: a person, not begun
    inside, said = threading.Event(), {}

    def slow_link():  # the first take-over holds its transaction open a while
        inside.set()
        time.sleep(0.5)
        return _link(store, "p001", "aa")()

    def first():
        said["first"] = store.hand_to_bot(STUDY, "p001", slow_link, population_seed=1)

    thread = threading.Thread(target=first)
    thread.start()
    assert inside.wait(10.0)
    with StudyStore.open(database) as other, pytest.raises(StoreError, match="population seed 1, not 2"):
        other.hand_to_bot(STUDY, "p001", _link(other, "p001", "bb"), population_seed=2)
    thread.join(10.0)
    assert said == {"first": "aa"} and store.population_seed(STUDY, "p001") == 1
    assert _synthetic_payloads(store) == [("p001", {"population_seed": 1})]
    assert store.events(STUDY)["kind"].tolist() == ["synthetic", "participant_link"]
