"""Test-run wiring shared by every folder: how ``make test`` spreads the tests over its worker processes.

``make test`` runs pytest in two worker processes (``-n 2 --dist loadgroup``). A test that uses a session fixture
of a folder's ``conftest.py`` (a fitted model, a task set with its oracle labels: seconds to minutes each) joins
that folder's xdist group, so all its users run on one worker and the fixture is built once, as in a serial run;
every other test file is a group of its own, so long files (the study app's servers, the demo) spread over both.
"""

from pathlib import Path

import pytest

TESTS = Path(__file__).parent


def xdist_group(item) -> str:
    """The folder of the first folder-level session fixture the test uses, else the test's file."""
    info = getattr(item, "_fixtureinfo", None)  # pytest's record of a test's fixtures; not public API, so
    for definitions in info.name2fixturedefs.values() if info is not None else ():  # without it: files only
        fixture = definitions[-1]
        folder = getattr(fixture, "baseid", "")  # a conftest's folder; plugins' fixtures (tmp_path_factory): ""
        if fixture.scope == "session" and folder:
            return folder
    return str(Path(item.path).relative_to(TESTS))


def pytest_collection_modifyitems(config, items):
    for item in items:
        item.add_marker(pytest.mark.xdist_group(xdist_group(item)))
