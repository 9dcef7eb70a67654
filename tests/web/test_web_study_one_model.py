"""Two servers of one MIND MELD study on one database, each with its own ``STUDY-files`` folder (two ``serve`` on one
SQLite URL from two folders; two sites on one PostgreSQL database): the first to fit MIND MELD records its model in
the store, the other fits no other (1013, one line naming the record) and serves the same model once given a copy of
the first's ``STUDY-files/meld``; the derivations of the model are written in one transaction, and retried."""

import hashlib
import json
import shutil
import threading
from dataclasses import replace

import numpy as np
import pytest
from web_helpers import AUTH, EXPERIMENTER

from mindmeld_lfd.errors import ConfigError, ParticipantBusyError
from mindmeld_lfd.meld.model_files import model_identity
from mindmeld_lfd.study import calibration, calibration_data
from mindmeld_lfd.study.meld_record import MODEL_EVENT
from mindmeld_lfd.teachers.interface import Teacher
from mindmeld_lfd.web.protocol_inputs import StudyOptions
from mindmeld_lfd.web.protocols import NotReady
from mindmeld_lfd.web.state import AppState, ServerConfig

STUDY = "mindmeld-study"
TINY = StudyOptions(iterations=1, policy_epochs=1, policy_min_updates=10, meld_epochs=2, time_limit=3.0,
                    practice_seconds=2.0)  # fmt: skip
PEOPLE = [(-60.0, 1.0), (-20.0, 1.2)]
"""Two calibration people: the recorded command times a gain plus an offset (wheel degrees)."""


class Offset(Teacher):
    """A calibration person: the recorded rollout's command times ``gain`` plus ``bias`` (wheel degrees)."""

    def __init__(self, bias: float, gain: float):
        self.bias, self.gain = bias, gain

    def act(self, observation) -> float:
        return float(np.clip(self.gain * observation.wheel_command + self.bias, -540.0, 540.0))


@pytest.fixture(params=["sqlite", "postgresql"])
def database(request, tmp_path):
    """One study database for both servers: a SQLite URL (the files folder is then the working folder's, as for any
    URL), or the PostgreSQL test database (skipped without one)."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'study.db'}"
    return request.getfixturevalue("postgres_url")


def _server(database, folder, monkeypatch, task_set, **options) -> AppState:
    """A server as ``serve`` opens it, started in ``folder`` (its ``STUDY-files`` folder is there)."""
    folder.mkdir(exist_ok=True)
    monkeypatch.chdir(folder)
    config = ServerConfig(db=database, experimenter_token=EXPERIMENTER, study=STUDY, protocol=STUDY,
                          study_options=replace(TINY, **options))  # fmt: skip
    return AppState.open(config, task_set)


def _calibrate(state: AppState, group: str, people) -> list[str]:
    """Enrol one participant of ``group`` per (bias, gain) and run their calibration tasks."""
    names = state.store.enrol(STUDY, len(people), lambda names: state.protocol.add(names, group))
    for name, (bias, gain) in zip(names, people, strict=True):
        calibration.run_calibration(state.store, STUDY, name, Offset(bias, gain), state.task_set)
    return names


def _meld(tmp_path, site):
    return tmp_path / site / f"{STUDY}-files" / "meld"


def _sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _records(store):
    events = store.events(STUDY)
    return [json.loads(payload) for payload in events.loc[events["kind"] == MODEL_EVENT, "payload"]]


def _training(store) -> dict:
    stored = store.embeddings(STUDY)
    stored = stored[stored["source"] == calibration_data.TRAINING_SOURCE]
    return {p: np.asarray(v) for p, v in zip(stored["participant"], stored["vector"], strict=True)}


@pytest.fixture
def two_sites(database, tmp_path, monkeypatch, task_set):
    """Sites a and b on one database; a's calibration group (p001, p002) and a test participant (p003) done."""
    a = _server(database, tmp_path / "a", monkeypatch, task_set)
    people = _calibrate(a, "calibration", PEOPLE)
    (tested,) = _calibrate(a, "test", [(30.0, 0.9)])
    b = _server(database, tmp_path / "b", monkeypatch, task_set)
    yield a, b, people, tested
    a.store.close()
    b.store.close()


def test_the_second_site_fits_no_other_model_and_serves_a_copy_of_the_first_s(two_sites, tmp_path, task_set):
    a, b, people, tested = two_sites
    model = a.protocol.ctx.model()  # site a's first test participant: a fits, and records its model
    meld = _meld(tmp_path, "a")
    digest = _sha256(meld / "weights.pt")
    (record,) = _records(a.store)
    assert record["model_sha256"] == model_identity(meld) and record["participants"] == people == ["p001", "p002"]
    assert record["folder"] == str(meld.resolve()) and record["given"] is False
    with pytest.raises(NotReady) as refused:  # site b has no model: it does not fit one of its own
        b.protocol.ctx.model()
    line = str(refused.value)
    assert "\n" not in line and "has no MIND MELD model" in line and "fits no other" in line
    assert f"fitted on p001, p002 in {record['host']}:{meld.resolve()}" in line
    assert f"weights.pt SHA-256 {digest[:12]}..." in line and "the MIND MELD model recorded in the store (20" in line
    assert "copy the fitting server's STUDY-files/meld" in line and str(_meld(tmp_path, "b")) in line
    assert "--meld-model DIR" in line and "marker" not in line  # no folder at all: nothing about a marker
    assert not _meld(tmp_path, "b").exists() and len(_records(a.store)) == 1
    # the stored training embeddings are the recorded model's, for exactly those it was fitted on
    stored = _training(a.store)
    assert sorted(stored) == people
    for participant in people:
        np.testing.assert_allclose(stored[participant], model.embeddings_[participant], rtol=0, atol=1e-12)
    # a copy without its complete marker: refused still, and told to copy the marker too
    shutil.copytree(meld, _meld(tmp_path, "b"), ignore=shutil.ignore_patterns("complete"))
    with pytest.raises(NotReady) as unmarked:
        b.protocol.ctx.model()
    no_marker = "(no `complete` marker: copy the whole folder, marker included) and fits no other"
    assert f"has no MIND MELD model in {_meld(tmp_path, 'b')} {no_marker}" in str(unmarked.value)
    shutil.rmtree(_meld(tmp_path, "b"))
    # given a copy of a's STUDY-files/meld, b serves the same model: the same embedding of the test participant
    shutil.copytree(meld, _meld(tmp_path, "b"))
    copy = b.protocol.ctx.model()
    own = calibration_data.calibration_dataset(b.store, STUDY, task_set, [tested])
    w_a, w_b = model.embed(own).w, copy.embed(own).w
    assert np.abs(np.asarray(w_a)).max() > 0
    np.testing.assert_array_equal(np.asarray(w_b), np.asarray(w_a))
    assert len(_records(a.store)) == 1 and _training(b.store).keys() == stored.keys()


def test_a_site_with_another_model_or_a_fit_that_lost_the_race_is_refused(two_sites, tmp_path, monkeypatch):
    from mindmeld_lfd.web import protocols

    a, b, people, _ = two_sites
    a.protocol.ctx.model()
    meld = _meld(tmp_path, "a")
    # b's folder holds another model (here: a's with its config.json written out differently)
    other = _meld(tmp_path, "b")
    shutil.copytree(meld, other)
    config = json.loads((other / "config.json").read_text(encoding="utf-8"))
    (other / "config.json").write_text(json.dumps(config, indent=3), encoding="utf-8")
    with pytest.raises(NotReady) as refused:
        b.protocol.ctx.model()
    line = str(refused.value)
    assert f"has another one ({other}, weights.pt SHA-256 {_sha256(other / 'weights.pt')[:12]}...)" in line
    assert f"weights.pt SHA-256 {_sha256(meld / 'weights.pt')[:12]}" in line and "fitted on p001, p002" in line
    assert other.exists()  # the lab's files are left as they are
    # b fits because it found no record, but a's record commits first: b's fit is discarded, and b refuses
    shutil.rmtree(other)
    monkeypatch.setattr(protocols, "recorded_model", lambda store, study: None)
    with pytest.raises(NotReady) as lost:
        b.protocol.ctx.model()
    assert "has another one" in str(lost.value) and "fitted on p001, p002" in str(lost.value)
    assert not other.exists() and not other.with_name("meld.partial").exists()
    assert len(_records(a.store)) == 1 and _records(a.store)[0]["model_sha256"] == model_identity(meld)
    # a site given another --meld-model is refused at its start already (the study's config records which)
    given = tmp_path / "given"
    shutil.copytree(meld, given)
    with pytest.raises(ConfigError, match="model_identity"):
        _server(a.config.db, tmp_path / "c", monkeypatch, a.task_set, meld_model=str(given)).store.close()


def _forget_model_identity(store) -> None:
    """The study as stored before its config recorded the ``--meld-model``'s identity (a restart is not checked on
    it)."""
    from sqlalchemy import select, update

    from mindmeld_lfd.store.schema import Study

    with store.engine.begin() as connection:
        config = dict(connection.scalar(select(Study.config).where(Study.name == STUDY)))
        del config["model_identity"]
        connection.execute(update(Study).where(Study.name == STUDY).values(config=config))


def test_a_given_model_is_recorded_and_a_site_without_it_is_refused(database, tmp_path, monkeypatch, task_set):
    source = _server(f"sqlite:///{tmp_path / 'other.db'}", tmp_path / "o", monkeypatch, task_set)
    _calibrate(source, "calibration", PEOPLE)
    source.protocol.ctx.model()
    source.store.close()
    given = _meld(tmp_path, "o")
    a = _server(database, tmp_path / "a", monkeypatch, task_set, meld_model=str(given))
    try:
        _calibrate(a, "test", [(30.0, 0.9)])
        a.protocol.ctx.model()
        (record,) = _records(a.store)
        assert record["given"] is True and record["participants"] == [] and record["folder"] == str(given.resolve())
        assert record["model_sha256"] == model_identity(given) and _training(a.store) == {}
        with pytest.raises(ConfigError, match="model_identity"):  # without it, refused at the start
            _server(database, tmp_path / "b", monkeypatch, task_set).store.close()
        _forget_model_identity(a.store)  # a study whose config did not record it: the record refuses b
        b = _server(database, tmp_path / "b", monkeypatch, task_set)
        try:
            with pytest.raises(NotReady) as refused:
                b.protocol.ctx.model()
        finally:
            b.store.close()
        line = str(refused.value)
        assert f"given as --meld-model {given.resolve()}" in line and "has no MIND MELD model" in line
        assert f"start this server with --meld-model DIR holding that model ({given.resolve()} on " in line
        assert f"weights.pt SHA-256 {_sha256(given / 'weights.pt')[:12]}..." in line
    finally:
        a.store.close()


def test_derivations_that_fail_are_written_with_the_next_test_participant(two_sites, monkeypatch):
    a, _, people, _ = two_sites
    record, calls = calibration_data.record_mindmeld_derivations, []

    def fails_once(*args):
        calls.append(list(args[4]))
        if len(calls) == 1:
            raise ParticipantBusyError("written meanwhile by another server")
        return record(*args)

    monkeypatch.setattr(calibration_data, "record_mindmeld_derivations", fails_once)
    with pytest.raises(ParticipantBusyError):
        a.protocol.ctx.model()  # the first test participant's session stops (1013)
    assert _training(a.store) == {}
    model = a.protocol.ctx.model()  # the next one: the saved model is loaded and its derivations written
    assert calls == [people, people]
    assert sorted(_training(a.store)) == people
    np.testing.assert_allclose(_training(a.store)["p001"], model.embeddings_["p001"], rtol=0, atol=1e-12)
    ticks = a.store.ticks(STUDY, participant=people, kind="calibration")
    practice = ticks["task"].isin([t.name for t in a.task_set.practice_tasks])
    assert ticks.loc[~practice, "corrected"].notna().all()


def test_a_participant_reset_since_the_fit_is_skipped_and_the_rest_derived(two_sites, tmp_path, monkeypatch, caplog):
    """p001 was reset after the model was fitted on p001 and p002: the restarted server still serves it, records
    p002's training embedding and corrections, and warns once naming p001."""
    a, _, people, _ = two_sites
    model = a.protocol._load_or_fit()[0]  # fitted and saved; its derivations not written yet
    a.store.reset_participant(STUDY, "p001", force=True)
    a.store.close()
    restarted = _server(a.config.db, tmp_path / "a", monkeypatch, a.task_set)
    try:
        with caplog.at_level("WARNING", logger="mindmeld_lfd.study.calibration_data"):
            restarted.protocol.ctx.model()
        stored = _training(restarted.store)
        assert sorted(stored) == ["p002"]
        np.testing.assert_allclose(stored["p002"], model.embeddings_["p002"], rtol=0, atol=1e-12)
        ticks = restarted.store.ticks(STUDY, participant=people, kind="calibration")
        practice = ticks["task"].isin([t.name for t in restarted.task_set.practice_tasks])
        assert set(ticks["participant"]) == {"p002"} and ticks.loc[~practice, "corrected"].notna().all()
        warned = [r.getMessage() for r in caplog.records if r.name == "mindmeld_lfd.study.calibration_data"]
        assert len(warned) == 1 and "p001" in warned[0] and "p002" not in warned[0]
    finally:
        restarted.store.close()


def test_derivations_meanwhile_of_another_site_do_not_fail_either(two_sites):
    """Site b derives the same model's embeddings while site a is between reading which are stored and writing
    them: b waits for a's transaction, then finds them written; neither fails."""
    a, b, people, _ = two_sites
    model = a.protocol._load_or_fit()[0]  # fitted and recorded, its derivations not written yet
    read, errors, other = a.store.embeddings, [], []

    def derive_at_b():
        try:
            other.append(calibration_data.record_mindmeld_derivations(b.store, STUDY, b.task_set, model, people))
        except Exception as error:  # noqa: BLE001 - the test reports it
            errors.append(error)

    thread = threading.Thread(target=derive_at_b)

    def embeddings_then_b(study):  # a has read which training embeddings are stored; b now derives
        answer = read(study)
        if not thread.is_alive() and not other and not errors:
            thread.start()
            thread.join(timeout=2.0)  # b waits for a's transaction (without it, b writes now)
        return answer

    a.store.embeddings = embeddings_then_b
    try:
        filled = calibration_data.record_mindmeld_derivations(a.store, STUDY, a.task_set, model, people)
    finally:
        del a.store.embeddings
    thread.join(timeout=30.0)
    assert errors == [] and filled == 24 and other == [0]  # a filled both people's 12 tasks; b found them filled
    assert sorted(_training(a.store)) == people


@pytest.mark.slow
def test_the_second_site_s_test_participant_is_told_over_the_socket(
    tmp_path, monkeypatch, task_set, make_client, caplog
):
    """The refusal as the participant meets it: the page's notice says only that the model is not here (no other
    server's host or folders, no one else's pseudonyms) and the socket closes with 1013 and that line; the whole
    line, what to do, goes to the experimenter's log."""
    from mindmeld_lfd.web.bot import BotClient, BotResult, bot_teachers, scene_oracles
    from mindmeld_lfd.web.protocols import MODEL_ELSEWHERE

    database = f"sqlite:///{tmp_path / 'study.db'}"
    a = _server(database, tmp_path / "a", monkeypatch, task_set)
    try:
        _calibrate(a, "calibration", PEOPLE)
        _calibrate(a, "test", [(30.0, 0.9)])
        a.protocol.ctx.model()
    finally:
        a.store.close()
    (tmp_path / "b").mkdir()
    monkeypatch.chdir(tmp_path / "b")
    client = make_client(db=database, protocol=STUDY, study=STUDY, study_options=TINY)
    response = client.post("/api/participants", json={"count": 1, "group": "test"}, headers=AUTH)
    (link,) = response.json()["participants"]
    (teacher,) = bot_teachers(1, 5, task_set, oracle=scene_oracles())
    result = BotResult(link["participant"])
    bot, notices = BotClient(teacher, result), []
    with (
        caplog.at_level("WARNING", logger="mindmeld_lfd.web"),
        client.websocket_connect(f"/ws?token={link['token']}") as ws,
    ):
        bot.connected()
        for _ in range(50_000):
            message = ws.receive()
            if message["type"] == "websocket.close":
                break
            data = json.loads(message["text"])
            if data["type"] == "notice" and data["step"] == "waiting":
                notices.append(data["text"])
            for reply in bot.on_message(data):
                ws.send_text(reply)
    assert message["type"] == "websocket.close" and message["code"] == 1013
    assert notices == [MODEL_ELSEWHERE] and message["reason"] == MODEL_ELSEWHERE
    (line,) = [
        r.getMessage() for r in caplog.records if "is served with the MIND MELD model recorded" in r.getMessage()
    ]
    assert "has no MIND MELD model" in line and "copy the fitting server's STUDY-files/meld" in line
    assert f"weights.pt SHA-256 {_sha256(_meld(tmp_path, 'a') / 'weights.pt')[:12]}..." in line
    assert not _meld(tmp_path, "b").exists()
    assert len(client.app.state.study.store.trials(STUDY, participant=link["participant"])) == 17  # up to the model
