"""The seed-0 calibration task set with its oracle labels, built once for every test file of this folder."""

import pytest

from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
from mindmeld_lfd.tasks.io import write_task_set


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("oracle_cache")


@pytest.fixture(scope="session")
def task_set(cache_dir):
    return build_task_set(CalibrationConfig(seed=0), cache_dir=cache_dir)


@pytest.fixture(scope="session")
def task_dir(task_set, tmp_path_factory):
    """The task set written to a folder; tests copy it before they change anything in it."""
    folder = tmp_path_factory.mktemp("tasks")
    write_task_set(task_set, folder)
    return folder
