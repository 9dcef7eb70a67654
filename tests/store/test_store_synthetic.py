"""Each participant says whether it is a synthetic teacher or a person: enrolled so, exported so, and an old store
(schema revision 0001, before the flag) upgraded to read its people as people."""

import sqlite3

import pandas as pd
import pytest
from alembic import command
from sqlalchemy import create_engine
from store_fixtures import STUDY, study_record, trial

from mindmeld_lfd.errors import RecordError, StoreError
from mindmeld_lfd.store import ParticipantRecord, StudyStore, export_study, status_summary
from mindmeld_lfd.store.engine import alembic_config


def _add_people(store: StudyStore):
    """The study app's ``add``: participants with no true style (people and bots alike)."""
    return lambda names: store.add_participants(STUDY, [ParticipantRecord(n, "test") for n in names])


def test_enrol_marks_bots_synthetic_and_people_not(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        people = store.enrol(STUDY, 2, _add_people(store))
        bots = store.enrol(STUDY, 3, _add_people(store), synthetic=True)
        more_people = store.enrol(STUDY, 1, _add_people(store))
        frame = store.participants(STUDY).set_index("participant")
        assert frame["synthetic"].dtype == bool
        assert (people, bots, more_people) == (["p001", "p002"], ["p003", "p004", "p005"], ["p006"])
        assert frame["synthetic"].to_dict() == {"p001": False, "p002": False, "p003": True, "p004": True,
                                                "p005": True, "p006": False}  # fmt: skip
        assert store.participant(STUDY, "p004")[0].synthetic and not store.participant(STUDY, "p006")[0].synthetic
        with pytest.raises(StoreError, match="synthetic must be True or False, got 'yes'"):
            store.enrol(STUDY, 1, _add_people(store), synthetic="yes")
        assert len(store.participants(STUDY)) == 6
        assert status_summary(store, STUDY)["participants"]["synthetic"] == 3  # `study status` says how many bots


def test_a_record_carries_its_flag_and_checks_it(tmp_path):
    with pytest.raises(RecordError, match="ParticipantRecord.synthetic must be True or False, got 1"):
        ParticipantRecord("p01", "test", synthetic=1)
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [ParticipantRecord("p01", "calibration", (), {"gain": 1.2}, synthetic=True),
                                       ParticipantRecord("p02", "calibration")])  # fmt: skip
        assert store.participants(STUDY)["synthetic"].tolist() == [True, False]
        assert store.participant(STUDY, "p01")[0] == ParticipantRecord(
            "p01", "calibration", (), {"gain": 1.2}, synthetic=True
        )


def test_the_export_s_participants_table_has_the_flag(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.enrol(STUDY, 1, _add_people(store))
        store.enrol(STUDY, 2, _add_people(store), synthetic=True)
        paths = export_study(store, STUDY, tmp_path / "export")
    exported = pd.read_parquet(paths["participants"])
    assert exported["synthetic"].dtype == bool
    assert dict(zip(exported["participant"], exported["synthetic"], strict=True)) == {
        "p001": False,
        "p002": True,
        "p003": True,
    }


def _store_at_0001(path) -> None:
    """A store as mindmeld-lfd wrote it before the flag: schema revision 0001; a study the study app ran (a
    participant_link event) with a person (no true style, stored as the JSON text 'null'), a simulated synthetic
    teacher (a true style) and a person (SQL NULL); and a simulated study (no link event) whose ``--teacher-factory``
    teachers have no true style."""
    engine = create_engine(f"sqlite:///{path}")
    config = alembic_config()
    with engine.begin() as connection:
        config.attributes["connection"] = connection
        command.upgrade(config, "0001_initial")
    engine.dispose()
    with sqlite3.connect(path) as connection:
        connection.execute("PRAGMA foreign_keys = ON")
        connection.execute(
            "INSERT INTO studies (id, name, kind, config, seed, code_version, created_at) "
            "VALUES (1, ?, 'mindmeld', '{}', 7, '0.1', '2026-03-01 09:30:00')",
            (STUDY,),
        )
        for pid, name, style in ((1, "p001", "null"), (2, "p002", '{"gain": 1.5}'), (3, "p003", None)):
            connection.execute(
                "INSERT INTO participants (id, study_id, pseudonym, group_name, condition_order, true_style, status) "
                "VALUES (?, 1, ?, 'calibration', '[]', ?, 'in_progress')",
                (pid, name, style),
            )
        connection.execute(
            "INSERT INTO events (participant_id, time, kind, payload) VALUES (1, '2026-03-01 09:31:00', 'begin', '{}')"
        )
        connection.execute(
            "INSERT INTO events (participant_id, time, kind, payload) "
            "VALUES (3, '2026-03-01 09:30:30', 'participant_link', '{\"token_sha256\": \"00\"}')"
        )
        connection.execute(
            "INSERT INTO studies (id, name, kind, config, seed, code_version, created_at) "
            "VALUES (2, 'simulated', 'mindmeld', '{}', 7, '0.1', '2026-03-01 09:30:00')"
        )
        for pid, name in ((4, "c01"), (5, "t01")):
            connection.execute(
                "INSERT INTO participants (id, study_id, pseudonym, group_name, condition_order, true_style, status) "
                "VALUES (?, 2, ?, 'calibration', '[]', 'null', 'complete')",
                (pid, name),
            )


def test_an_old_store_is_upgraded_and_reads_its_people_as_people(tmp_path):
    path = tmp_path / "old.db"
    _store_at_0001(path)
    with StudyStore.open(path) as store:
        assert store.revision == "0002_participant_synthetic"
        frame = store.participants(STUDY).set_index("participant")
        # a person (no true style, JSON null or SQL NULL) stays a person; a simulated teacher (a true style) is synthetic
        assert frame["synthetic"].to_dict() == {"p001": False, "p002": True, "p003": False}
        # a study without a link event is a simulation: its teachers are synthetic, a true style or not
        assert store.participants("simulated").set_index("participant")["synthetic"].to_dict() == {
            "c01": True,
            "t01": True,
        }
        assert len(store.events(STUDY)) == 2  # the column is added in place: nothing that refers to it is lost
        store.record_trial(STUDY, trial("p001", 0))  # the upgraded store takes new data
        assert len(store.trials(STUDY)) == 1
        # a resumed runner adding its participants again is not refused over the flag an older store did not hold
        assert store.add_participants(STUDY, [ParticipantRecord("p001", "calibration", (), None, synthetic=True)]) == 0
        assert not store.participant(STUDY, "p001")[0].synthetic


def test_simulated_participants_are_stored_synthetic(tmp_path):
    """The simulated MIND MELD study's participants (``ensure_study``) are synthetic teachers."""
    from types import SimpleNamespace

    from mindmeld_lfd.study.study_config import StudyConfig
    from mindmeld_lfd.study.study_setup import ensure_study

    task = SimpleNamespace(name="task_01", rollout=SimpleNamespace(length=10))
    task_set = SimpleNamespace(config=SimpleNamespace(seed=0), tasks=[task], practice_tasks=[])
    config = StudyConfig(calibration_participants=2, test_participants=3)
    with StudyStore.create(tmp_path / "study.db") as store:
        ensure_study(store, config, task_set)
        frame = store.participants(config.study)
    assert len(frame) == 5 and frame["synthetic"].all()


def _migrate_while_locked(path) -> StoreError:
    """What opening the store at ``path`` raises while another connection holds its write lock."""
    from sqlalchemy.engine import make_url

    from mindmeld_lfd.store.engine import make_engine, migrate

    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")  # another writer: the upgrade cannot take the write lock
    try:
        engine = make_engine(make_url(f"sqlite:///{path}"), create=False, busy_timeout_s=0.1)
        with pytest.raises(StoreError) as refused:
            migrate(engine, create=False)
        engine.dispose()
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    return refused.value


def test_an_upgrade_that_cannot_write_says_it_is_an_upgrade(tmp_path):
    """Every reader (report, study status) upgrades an older store on opening; when it cannot write (a read-only
    file, another writer holding the lock) the error said only "attempt to write a readonly database"."""
    path = tmp_path / "old.db"
    _store_at_0001(path)
    with sqlite3.connect(path) as connection:  # as the store writes it
        connection.execute("PRAGMA journal_mode = WAL")
    said = str(_migrate_while_locked(path))
    assert "schema revision '0001_initial'" in said and "upgrades it to '0002_participant_synthetic'" in said
    assert "(database is locked)" in said and "upgrading needs write access" in said
    with StudyStore.open(path) as store:  # nothing was changed: it upgrades once it can write
        assert store.revision == "0002_participant_synthetic" and len(store.participants(STUDY)) == 3


def test_a_newer_store_that_cannot_be_locked_is_not_called_an_upgrade(tmp_path):
    """A store of a newer mindmeld-lfd, its write lock held elsewhere: the error claimed this version upgrades it."""
    path = tmp_path / "newer.db"
    StudyStore.create(path).close()
    with sqlite3.connect(path) as connection:
        connection.execute("UPDATE alembic_version SET version_num = '0099_future'")
    said = str(_migrate_while_locked(path))
    assert "database is locked" in said and "upgrade" not in said
