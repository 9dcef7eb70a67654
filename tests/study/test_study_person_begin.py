"""A person's session in the study app: begun once, and a reopening under other software leaves a record."""

import json

import mindmeld_lfd.store.store as store_module
from mindmeld_lfd.provenance import software_versions
from mindmeld_lfd.store import ParticipantRecord, StudyRecord, StudyStore
from mindmeld_lfd.study.person_study import begin_person
from mindmeld_lfd.study.surveys import SyntheticRespondent


def test_a_person_reopened_by_an_upgraded_server_gets_a_software_event(tmp_path, monkeypatch):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(StudyRecord("people", "mindmeld", {}, seed=0))
        store.add_participants("people", [ParticipantRecord("p01", "test", ("bc", "dagger", "mindmeld"))])
        _, status = begin_person(store, "people", "p01", SyntheticRespondent(0))
        assert status == "pending"
        _, status = begin_person(store, "people", "p01", SyntheticRespondent(0))  # reopened, same software
        events = store.events("people")
        assert status == "in_progress" and "software" not in set(events["kind"])
        upgraded = {**software_versions(), "scipy": "9.0"}
        monkeypatch.setattr(store_module, "software_versions", lambda: upgraded)
        begin_person(store, "people", "p01", SyntheticRespondent(0))
        events = store.events("people")
        assert events["kind"].tolist().count("begin") == 1
        (payload,) = events.loc[events["kind"] == "software", "payload"]
        assert json.loads(payload) == {"software": upgraded}
