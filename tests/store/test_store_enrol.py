"""``StudyStore.enrol``: new pseudonyms taken and added in one transaction, never one given out twice."""

import threading

import pytest
from sqlalchemy import func, select
from store_fixtures import STUDY, participant, study_record

from mindmeld_lfd.errors import StoreError
from mindmeld_lfd.store import ParticipantRecord, StudyStore
from mindmeld_lfd.store.enrolment import ENROL_ATTEMPTS
from mindmeld_lfd.store.schema import Participant

WRITERS, ROUNDS = 4, 5


@pytest.fixture(params=["sqlite", "postgresql"])
def database(request, tmp_path):
    if request.param == "sqlite":
        return str(tmp_path / "study.db")
    return request.getfixturevalue("postgres_url")


def _counting_add(store: StudyStore):
    """An ``add`` that, like the protocols' counterbalancing, counts the participants before it (a read)."""

    def add(names):
        before = len(store.participants(STUDY))
        store.add_participants(
            STUDY, [ParticipantRecord(n, "test", (), {"index": before + i}) for i, n in enumerate(names)]
        )

    return add


def test_concurrent_enrolments_give_every_name_once(database):
    with StudyStore.create(database) as store:
        store.add_study(study_record())
    given: list[list[str]] = [[] for _ in range(WRITERS)]
    errors: list[BaseException] = []
    start = threading.Barrier(WRITERS, timeout=30.0)

    def writer(k):
        try:
            with StudyStore.open(database) as store:  # a connection of its own, as another process would have
                start.wait()
                for r in range(ROUNDS):
                    given[k].extend(store.enrol(STUDY, 1 + (k + r) % 3, _counting_add(store)))
        except BaseException as error:  # reported below
            errors.append(error)

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(WRITERS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120.0)
    assert not errors and not any(t.is_alive() for t in threads), errors
    names = [n for names in given for n in names]
    wanted = sum(1 + (k + r) % 3 for k in range(WRITERS) for r in range(ROUNDS))  # 40
    assert len(names) == len(set(names)) == wanted
    with StudyStore.open(database) as store:
        stored = store.participants(STUDY)
        styles = {p: store.participant(STUDY, p)[0].true_style["index"] for p in stored["participant"]}
    assert sorted(stored["participant"]) == sorted(names) == [f"p{n:03d}" for n in range(1, wanted + 1)]
    # what add counted inside the transaction is what was written before it: p00k is the k-th participant
    assert styles == {f"p{n:03d}": n - 1 for n in range(1, wanted + 1)}


def test_enrol_continues_after_the_names_taken_and_fills_gaps(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant(n) for n in ("p001", "p003", "lab-7")])
        names = store.enrol(STUDY, 3, lambda names: store.add_participants(STUDY, [participant(n) for n in names]))
        assert names == ["p002", "p004", "p005"]
        assert sorted(store.participants(STUDY)["participant"]) == ["lab-7", "p001", "p002", "p003", "p004", "p005"]


def test_enrol_never_returns_a_name_it_did_not_add(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p001")])
        calls = []

        def adds_an_existing_one(names):  # as if a concurrent writer had stored the name first, identically
            calls.append(names)
            store.add_participants(STUDY, [participant("p001")])

        with pytest.raises(StoreError, match=f"in {ENROL_ATTEMPTS} attempts"):
            store.enrol(STUDY, 1, adds_an_existing_one)
        assert calls == [["p002"]] * ENROL_ATTEMPTS
        assert store.participants(STUDY)["participant"].tolist() == ["p001"]

        def adds_half(names):  # the second name is not added: the first is rolled back with it
            store.add_participants(STUDY, [participant(names[0])])

        with pytest.raises(StoreError, match="attempts"):
            store.enrol(STUDY, 2, adds_half)
        with store.engine.connect() as connection:
            assert connection.scalar(select(func.count()).select_from(Participant)) == 1


def test_enrol_refusals_write_nothing(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        for count in (0, -1, 1.5, True):
            with pytest.raises(StoreError, match="count of participants >= 1"):
                store.enrol(STUDY, count, lambda names: None)
        with pytest.raises(StoreError, match="no study 'other'"):
            store.enrol("other", 1, lambda names: None)

        def refused(names):
            store.add_participants(STUDY, [participant(names[0])])
            raise StoreError("the protocol refuses group 'x'")

        with pytest.raises(StoreError, match="refuses group"):
            store.enrol(STUDY, 1, refused)
        assert len(store.participants(STUDY)) == 0
        # the store works on after a failed enrolment (no unit left open in this thread)
        assert store.enrol(STUDY, 1, lambda names: store.add_participants(STUDY, [participant(names[0])])) == ["p001"]
