"""Whom the study app fits MIND MELD on (``serve --protocol mindmeld-study``, called on the protocol, no socket): the
calibration group's people, never pooled with its bots; its bots only when it has no person; a model fitted on bots
is kept once people are complete, with one warning line, not refitted."""

import json
import logging

import pytest

from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.person_study import Person
from mindmeld_lfd.study.surveys import SyntheticRespondent
from mindmeld_lfd.web.bot import bot_teachers, scene_oracles
from mindmeld_lfd.web.protocol_inputs import StudyOptions, load_inputs
from mindmeld_lfd.web.protocols import NotReady, make_protocol

STUDY = "mindmeld-study"
TINY = StudyOptions(iterations=1, policy_epochs=1, policy_min_updates=10, meld_epochs=2, time_limit=3.0,
                    practice_seconds=2.0)  # fmt: skip


@pytest.fixture(scope="module")
def teachers(task_set):
    return bot_teachers(5, 5, task_set, oracle=scene_oracles())


def _protocol(store, task_set, directory):
    """The full study's protocol as ``serve`` makes it (a restart: another one on the same store and folder)."""
    inputs = load_inputs(STUDY, STUDY, task_set.config.seed, 0, TINY)
    return make_protocol(STUDY, store, STUDY, task_set, 0, TINY, directory, None, inputs)


def _enrol(protocol, kinds, teachers, group="calibration", run=True):
    """One participant per letter of ``kinds`` (``h`` a person, ``b`` a bot), in that order, each run through the
    calibration group's part (practice drive and the 16 tasks) unless not ``run``; returns (people, bots)."""
    people, bots = [], []
    for kind in kinds:
        (name,) = protocol.store.enrol(STUDY, 1, lambda names: protocol.add(names, group), synthetic=kind == "b")
        if run:
            i = int(name[1:]) - 1
            protocol.run(name, Person(teachers[i], SyntheticRespondent(i)))
        (bots if kind == "b" else people).append(name)
    return people, bots


def _training_embeddings(store):
    embeddings = store.embeddings(STUDY)
    return sorted(embeddings.loc[embeddings["source"] == "training", "participant"])


def _corrected(store):
    ticks = store.ticks(STUDY, kind="calibration")
    return sorted(set(ticks.loc[ticks["corrected"].notna(), "participant"]))


def _marker(tmp_path):
    return json.loads((tmp_path / "meld" / "complete").read_text(encoding="utf-8"))


def test_a_calibration_group_of_people_and_bots_is_fitted_on_its_people_only(task_set, teachers, tmp_path, monkeypatch):
    from mindmeld_lfd.study import calibration_data

    derived = []
    record = calibration_data.record_mindmeld_derivations
    monkeypatch.setattr(calibration_data, "record_mindmeld_derivations",
                        lambda *args: derived.append(list(args[4])) or record(*args))  # fmt: skip
    store = StudyStore.create(tmp_path / "study.db")
    protocol = _protocol(store, task_set, tmp_path)
    people, bots = _enrol(protocol, "hbhb", teachers)
    assert (people, bots) == (["p001", "p003"], ["p002", "p004"])
    model = protocol.ctx.model()
    assert model.participants_ == people
    assert MindMeld.load(tmp_path / "meld").participants_ == people  # the saved model's config.json
    assert _marker(tmp_path) == {"participants": people, "synthetic": False}
    # embeddings and corrections written for exactly those it was fitted on
    assert derived == [people]
    assert _training_embeddings(store) == people
    assert _corrected(store) == people


def test_a_calibration_group_of_bots_only_is_fitted_on_its_bots(task_set, teachers, tmp_path):
    store = StudyStore.create(tmp_path / "study.db")
    protocol = _protocol(store, task_set, tmp_path)
    _, bots = _enrol(protocol, "bb", teachers)
    _enrol(protocol, "h", teachers, group="test", run=False)  # a person in the test group is not the calibration's
    assert protocol.ctx.model().participants_ == bots == ["p001", "p002"]
    assert _marker(tmp_path) == {"participants": bots, "synthetic": True}
    assert _training_embeddings(store) == bots and _corrected(store) == bots


def test_one_complete_person_beside_three_bots_is_not_ready_and_names_both(task_set, teachers, tmp_path):
    store = StudyStore.create(tmp_path / "study.db")
    protocol = _protocol(store, task_set, tmp_path)
    _enrol(protocol, "bhbb", teachers)
    with pytest.raises(NotReady) as refused:
        protocol.ctx.model()
    message = str(refused.value)
    assert "the calibration group's people, 1 of them complete" in message
    assert "its 3 complete bot(s) are not pooled with them" in message
    assert "run at least 2 calibration people first" in message and "--meld-model DIR" in message
    assert not (tmp_path / "meld").exists() and store.embeddings(STUDY).empty


def test_a_model_fitted_on_bots_is_kept_with_a_warning_once_people_are_complete(task_set, teachers, tmp_path, caplog):
    """A lab's dry run with bots, then people in the same study: the bots' model is not refitted (people may have
    been served by it), and the server says so in one line, in the running server and after a restart; a marker
    written before it recorded the kind still loads, the store telling the bots."""
    caplog.set_level(logging.WARNING, logger="mindmeld_lfd.web")
    store = StudyStore.create(tmp_path / "study.db")
    protocol = _protocol(store, task_set, tmp_path)
    _, bots = _enrol(protocol, "bb", teachers)
    protocol.ctx.model()
    saved = {f.name: f.read_bytes() for f in (tmp_path / "meld").iterdir()}
    people, _ = _enrol(protocol, "hh", teachers)
    assert people == ["p003", "p004"]

    def warnings():
        told = [r for r in caplog.records if r.name == "mindmeld_lfd.web" and r.levelno == logging.WARNING]
        caplog.clear()
        return [r.getMessage() for r in told]

    assert warnings() == []
    protocol.ctx.model()  # the running server: told once, with the next test participant
    (line,) = warnings()
    assert "fitted on 2 bot(s) (p001, p002) and is kept" in line and "now has 2 complete people" in line
    assert "serve --study NAME" in line and "--meld-model DIR" in line and "\n" not in line
    protocol.ctx.model()
    assert warnings() == []
    for marker in (None, {"participants": bots}):  # a restart; then one with a marker older than the kind
        if marker is not None:
            (tmp_path / "meld" / "complete").write_text(json.dumps(marker) + "\n", encoding="utf-8")
        model = _protocol(store, task_set, tmp_path).ctx.model()
        assert model.participants_ == bots
        (line,) = warnings()
        assert "fitted on 2 bot(s) (p001, p002) and is kept" in line
        assert _training_embeddings(store) == bots and _corrected(store) == bots
    saved["complete"] = (tmp_path / "meld" / "complete").read_bytes()
    assert {f.name: f.read_bytes() for f in (tmp_path / "meld").iterdir()} == saved  # not refitted


def test_a_given_model_records_no_training_embeddings_of_another_study_s_people(task_set, teachers, tmp_path):
    """--meld-model was trained on another study's p001, p002: they are not this study's p001, p002, whose
    training embeddings were recorded from it (the pseudonyms matched)."""
    from dataclasses import replace

    first = StudyStore.create(tmp_path / "a" / "study.db")
    fitted = _protocol(first, task_set, tmp_path / "a")
    _enrol(fitted, "hh", teachers)
    assert fitted.ctx.model().participants_ == ["p001", "p002"]
    options = replace(TINY, meld_model=str(tmp_path / "a" / "meld"))
    store = StudyStore.create(tmp_path / "b" / "study.db")
    inputs = load_inputs(STUDY, STUDY, task_set.config.seed, 0, options)
    given = make_protocol(STUDY, store, STUDY, task_set, 0, options, tmp_path / "b", None, inputs)
    people, _ = _enrol(given, "hh", teachers[2:] + teachers[:2])  # other teachers under the same names
    assert people == ["p001", "p002"] and given.ctx.model().participants_ == people
    assert _training_embeddings(store) == [] and _corrected(store) == []
    assert not (tmp_path / "b" / "meld").exists()  # nothing fitted here
