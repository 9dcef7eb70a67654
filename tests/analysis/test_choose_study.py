"""Which study of a store a command reads when none is named (``analysis.study.choose_study``)."""

import pytest

from mindmeld_lfd.analysis.study import choose_study
from mindmeld_lfd.errors import AnalysisError
from mindmeld_lfd.store import StudyRecord, StudyStore


def _store(folder, studies):
    folder.mkdir()
    store = StudyStore.create(f"sqlite:///{folder / 'study.db'}")
    for name, kind in studies:
        store.add_study(StudyRecord(name, kind, {}, seed=0))
    return store


def test_a_store_of_several_studies_none_a_mindmeld_one_asks_for_study(tmp_path):
    store = _store(tmp_path / "two", [("reciprocal-study", "reciprocal"), ("pilot", "reciprocal")])
    with pytest.raises(AnalysisError) as refused:
        choose_study(store, None)
    assert "holds 2 studies (pilot, reciprocal-study); choose one with --study" in str(refused.value)
    assert choose_study(store, "pilot") == "pilot"


def test_the_only_study_or_the_only_mindmeld_study_is_chosen_and_an_empty_store_says_so(tmp_path):
    assert choose_study(_store(tmp_path / "one", [("reciprocal-study", "reciprocal")]), None) == "reciprocal-study"
    both = _store(tmp_path / "both", [("reciprocal-study", "reciprocal"), ("meld", "mindmeld")])
    assert choose_study(both, None) == "meld"
    with pytest.raises(AnalysisError, match="holds no study yet"):
        choose_study(_store(tmp_path / "empty", []), None)
