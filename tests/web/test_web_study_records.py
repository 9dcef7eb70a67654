"""A restart with other settings is refused naming what differs (``web.study_records.add_study_checked``)."""

import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyRecord, StudyStore
from mindmeld_lfd.web.study_records import add_study_checked

COACH = {"perfect_embedding": [0.125, -0.5, 0.25, 0.75], "normals": {"over_under": [1.0, 0.0, 0.0, 0.0]}, "rounds": 4}


def test_a_restart_names_the_entry_of_a_long_setting_that_differs(tmp_path):
    store = StudyStore.create(f"sqlite:///{tmp_path / 'study.db'}")
    add_study_checked(store, StudyRecord("s", "reciprocal", {"coach": COACH, "rounds": 4}, seed=0))
    other = {**COACH, "normals": {"over_under": [0.0, 1.0, 0.0, 0.0]}}
    with pytest.raises(ConfigError) as refused:
        add_study_checked(store, StudyRecord("s", "reciprocal", {"coach": other, "rounds": 4}, seed=0))
    message = str(refused.value)
    assert "differs in: coach.normals.over_under (stored [1.0, 0.0, 0.0, 0.0], given [0.0, 1.0, 0.0, 0.0]))" in message
    assert "perfect_embedding" not in message and "rounds" not in message  # only what differs
    with pytest.raises(ConfigError, match=r"differs in: rounds \(stored 4, given 3\)\)"):
        add_study_checked(store, StudyRecord("s", "reciprocal", {"coach": COACH, "rounds": 3}, seed=0))
    add_study_checked(store, StudyRecord("s", "reciprocal", {"coach": COACH, "rounds": 4}, seed=0))  # the same: fine
    assert store.study("s").config == {"coach": COACH, "rounds": 4}
