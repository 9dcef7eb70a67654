"""Test-run wiring shared by every folder: how ``make test`` spreads the tests over its worker processes.

``make test`` runs pytest in two worker processes (``-n 2 --dist loadgroup``). A test that uses a session fixture
of a folder's ``conftest.py`` (a fitted model, a task set with its oracle labels: seconds to minutes each) joins
that folder's xdist group, so all its users run on one worker and the fixture is built once, as in a serial run;
every other test file is a group of its own, so long files (the study app's servers, the demo) spread over both.
The study app's folder is grouped by file although it has a session fixture: its task set takes seconds.

It also holds the one fixture more than one folder uses: ``postgres_url``, the PostgreSQL database the store's
PostgreSQL tests run on (``.ci/run`` starts one with ``.ci/postgres``; elsewhere those tests are skipped).
"""

import os
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
POSTGRES_URL = os.environ.get("MINDMELD_LFD_TEST_POSTGRES_URL")


PER_FILE_FOLDERS = ("tests/web",)
"""Folders whose session fixtures take seconds (the study app's task set, built once per worker): their files are
groups of their own, so the long real-server files spread over both workers instead of queueing on one (that folder
is about 40 % of the suite's time)."""


def xdist_group(item) -> str:
    """The folder of the first folder-level session fixture the test uses (not one of :data:`PER_FILE_FOLDERS`),
    else the test's file."""
    info = getattr(item, "_fixtureinfo", None)  # pytest's record of a test's fixtures; not public API, so
    for definitions in info.name2fixturedefs.values() if info is not None else ():  # without it: files only
        fixture = definitions[-1]
        folder = getattr(fixture, "baseid", "")  # a conftest's folder; plugins' fixtures (tmp_path_factory): ""
        if fixture.scope == "session" and folder and folder not in PER_FILE_FOLDERS:
            return folder
    return str(Path(item.path).relative_to(TESTS))


def pytest_collection_modifyitems(config, items):
    for item in items:
        item.add_marker(pytest.mark.xdist_group(xdist_group(item)))


@pytest.fixture
def postgres_url() -> str:
    """A SQLAlchemy URL of an empty PostgreSQL database for the test: the database ``MINDMELD_LFD_TEST_POSTGRES_URL``
    names, or under pytest-xdist one of its own per worker beside it (made on first use; each test drops and
    makes again its ``public`` schema, so two workers must not share one); skipped where the variable is unset."""
    if not POSTGRES_URL:
        pytest.skip("MINDMELD_LFD_TEST_POSTGRES_URL is not set (no PostgreSQL to test on; .ci/postgres starts one)")
    from sqlalchemy import create_engine, make_url, text

    url = make_url(POSTGRES_URL)
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:
        server = create_engine(url, isolation_level="AUTOCOMMIT")
        name = f"{url.database}_{worker}"
        with server.connect() as connection:
            if not connection.execute(text("SELECT 1 FROM pg_database WHERE datname = :n"), {"n": name}).scalar():
                connection.execute(text(f'CREATE DATABASE "{name}"'))
        server.dispose()
        url = url.set(database=name)
    engine = create_engine(url)
    with engine.begin() as connection:
        connection.execute(text("DROP SCHEMA public CASCADE"))
        connection.execute(text("CREATE SCHEMA public"))
    engine.dispose()
    return url.render_as_string(hide_password=False)
