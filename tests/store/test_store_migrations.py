"""The schema is under Alembic: a new store is at the head revision, the ORM matches the migrations, newer is refused."""

import sqlite3

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from store_fixtures import STUDY, participant, study_record, trial

from mindmeld_lfd.errors import SchemaVersionError, StoreError
from mindmeld_lfd.store import StudyStore, current_revision, head_revision
from mindmeld_lfd.store.engine import MIGRATIONS
from mindmeld_lfd.store.schema import Base

HEAD = "0002_participant_synthetic"
TABLES = [
    "alembic_version",
    "embeddings",
    "events",
    "participants",
    "policies",
    "studies",
    "survey_responses",
    "trial_ticks",
    "trials",
]


def _tables(path):
    with sqlite3.connect(path) as connection:
        rows = connection.execute("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name").fetchall()
    return [row[0] for row in rows]


def test_a_fresh_store_is_at_the_head_revision(tmp_path):
    assert head_revision() == HEAD
    assert (MIGRATIONS / "versions" / f"{HEAD}.py").is_file() and (MIGRATIONS / "env.py").is_file()
    with StudyStore.create(tmp_path / "study.db") as store:
        assert store.revision == current_revision(store.engine) == HEAD
    assert _tables(tmp_path / "study.db") == TABLES


def test_the_migrations_build_exactly_the_orm_schema(tmp_path):
    """A column, index or table added to schema.py without a migration shows up here."""
    with StudyStore.create(tmp_path / "study.db") as store, store.engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        differences = compare_metadata(context, Base.metadata)
    assert differences == []


def test_the_database_checks_what_the_records_check(tmp_path):
    """The schema's own constraints hold for a writer that bypasses the records (another program, a bug)."""
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(study_record())
        store.add_participants(STUDY, [participant("p01")])
        store.begin_participant(STUDY, "p01")
        store.record_trial(STUDY, trial("p01", 0))
    with sqlite3.connect(tmp_path / "study.db") as connection:
        connection.execute("PRAGMA foreign_keys = ON")
        for column, value in (("condition", "'melded'"), ("iteration", "-1"), ("final_distance", "-2.0")):
            with pytest.raises(sqlite3.IntegrityError, match="CHECK constraint failed"):
                connection.execute(f"UPDATE trials SET {column} = {value}")
        with pytest.raises(sqlite3.IntegrityError, match="FOREIGN KEY"):
            connection.execute("UPDATE trials SET participant_id = 99")


def test_an_older_store_is_upgraded_when_opened(tmp_path):
    path = tmp_path / "study.db"
    StudyStore.create(path).close()
    with sqlite3.connect(path) as connection:  # as if written before any revision: the schema is rebuilt
        for table in reversed(TABLES):
            connection.execute(f"DROP TABLE {table}")
    with StudyStore.create(path) as store:
        assert store.revision == HEAD
    assert _tables(path) == TABLES


def test_a_store_from_a_newer_version_is_refused_and_left_alone(tmp_path):
    path = tmp_path / "study.db"
    with StudyStore.create(path) as store:
        store.add_study(study_record())
    with sqlite3.connect(path) as connection:
        connection.execute("UPDATE alembic_version SET version_num = '0002_from_the_future'")
    for opener in (StudyStore.open, StudyStore.create):
        with pytest.raises(SchemaVersionError) as raised:
            opener(path)
        message = str(raised.value)
        assert "schema revision '0002_from_the_future', newer than this mindmeld-lfd knows" in message
        assert f"head {HEAD!r}" in message and "upgrade mindmeld-lfd" in message
    assert isinstance(raised.value, StoreError)
    with sqlite3.connect(path) as connection:
        assert connection.execute("SELECT version_num FROM alembic_version").fetchone()[0] == "0002_from_the_future"
        assert connection.execute("SELECT name FROM studies").fetchone()[0] == STUDY


def test_an_empty_database_needs_create(tmp_path):
    path = tmp_path / "empty.db"
    path.touch()
    with pytest.raises(
        StoreError, match=r"has no study schema yet \(an empty database\): `mindmeld-lfd serve --db` sets one up"
    ):
        StudyStore.open(path)
    with StudyStore.create(path) as store:
        assert store.revision == HEAD
