"""Test-run wiring shared by every folder: each top-level folder of ``tests/`` is one xdist group.

``make test`` runs pytest in two worker processes (``-n 2 --dist loadgroup``). The session fixtures of a folder
(a fitted model, a task set with its oracle labels) cost seconds to minutes, so a folder's tests stay together
on one worker and each fixture is built once per run, as in a serial run.
"""

from pathlib import Path

import pytest

TESTS = Path(__file__).parent


def pytest_collection_modifyitems(config, items):
    for item in items:
        parts = Path(item.path).relative_to(TESTS).parts
        item.add_marker(pytest.mark.xdist_group(parts[0] if len(parts) > 1 else "top"))
