"""The store on PostgreSQL (a multi-site study): the same guarantees as on SQLite.

Runs only where ``MINDMELD_LFD_TEST_POSTGRES_URL`` names a database the tests may empty (``.ci/run`` starts one
with ``.ci/postgres start DIR``, which prints such a URL; the ``postgres`` extra installs psycopg). Every test
drops and recreates the ``public`` schema of that database (the ``postgres_url`` fixture of tests/conftest.py).
"""

import subprocess
import time

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import create_engine, text
from store_fixtures import STUDY, WRITER, participant, same_ticks, study_record, subprocess_env, trial

import mindmeld_lfd.store.store as store_module
from mindmeld_lfd.errors import SchemaVersionError, StoreError
from mindmeld_lfd.store import StudyStore, head_revision
from mindmeld_lfd.store.schema import Base


def test_round_trip_atomicity_and_duplicates(postgres_url, monkeypatch):
    with StudyStore.create(postgres_url) as store:
        assert store.engine.dialect.name == "postgresql" and store.revision == head_revision()
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p01")])
        store.begin_participant(STUDY, "p01")
        first = trial("p01", 5)
        trial_id = store.record_trial(STUDY, first)
        row = store.trials(STUDY).iloc[0]
        assert row["final_distance"] == 5 / 7 + 1 / 3 and row["started_at"].to_pydatetime() == first.started_at
        assert same_ticks(store.tick_series(trial_id), first.ticks)
        with pytest.raises(StoreError, match="already recorded"):
            store.record_trial(STUDY, first)

        def broken(ticks):
            raise OSError("disk full")

        monkeypatch.setattr(store_module, "encode_ticks", broken)
        with pytest.raises(OSError):
            store.record_trial(STUDY, trial("p01", 6))
        monkeypatch.undo()
        assert store.trials(STUDY)["iteration"].tolist() == [5]
        with store.engine.connect() as connection:
            assert connection.execute(text("SELECT COUNT(*) FROM trial_ticks")).scalar() == 1
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            assert compare_metadata(context, Base.metadata) == []


def test_a_newer_schema_is_refused(postgres_url):
    StudyStore.create(postgres_url).close()
    engine = create_engine(postgres_url)
    with engine.begin() as connection:
        connection.execute(text("UPDATE alembic_version SET version_num = '0002_from_the_future'"))
    engine.dispose()
    with pytest.raises(SchemaVersionError, match="'0002_from_the_future', newer than this mindmeld-lfd knows"):
        StudyStore.open(postgres_url)


def test_concurrent_writers_lose_nothing(postgres_url):
    names, per_writer = ["w1", "w2", "w3"], 30
    start = str(time.time() + 3.0)
    procs = [
        subprocess.Popen(
            [*WRITER, postgres_url, name, str(per_writer), "100", start],
            env=subprocess_env(),
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
        )
        for name in names
    ]
    for proc in procs:
        _, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 0, stderr.decode()
    with StudyStore.open(postgres_url) as store:
        frame = store.trials(STUDY)
        for name in names:
            rows = frame[frame["participant"] == name]
            assert sorted(rows["iteration"]) == list(range(per_writer))
            last = rows.iloc[-1]
            assert same_ticks(
                store.tick_series(int(last["trial_id"])), trial(name, int(last["iteration"]), n=100).ticks
            )
        assert store.completed_participants(STUDY) == names


def test_a_snapshot_does_not_see_later_writes(postgres_url):
    with StudyStore.create(postgres_url) as store, StudyStore.open(postgres_url) as other:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p01")])
        store.begin_participant(STUDY, "p01")
        store.record_trial(STUDY, trial("p01", 0))
        with store.snapshot():
            assert len(store.trials(STUDY)) == 1
            other.record_trial(STUDY, trial("p01", 1))
            assert len(store.trials(STUDY)) == 1 and len(store.ticks(STUDY)) == 60
        assert len(store.trials(STUDY)) == 2
