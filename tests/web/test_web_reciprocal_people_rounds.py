"""The Reciprocal study with people stores each round as the simulated study does (``reciprocal_round`` events,
``round i`` embeddings), so that ``report`` runs on it; a resumed participant writes no round twice; the stored
config of a people study says what it was started with; ``--coach`` defaults to the model's ``coach.json``; a
POST without a body needs no Content-Length."""

# ruff: noqa: F811 - the tests take the model_and_coach fixture imported below
import json
import shutil
import socket
import time
from urllib.parse import urlparse

import httpx
import numpy as np
import pytest
from test_web_reciprocal import model_and_coach, reciprocal_client  # noqa: F401 - model_and_coach: a fixture
from web_helpers import AUTH, EXPERIMENTER, run_over_socket, serve_in_process

from mindmeld_lfd.meld.model_files import model_identity
from mindmeld_lfd.reciprocal.rounds import run_rounds
from mindmeld_lfd.store import StudyRecord, StudyStore
from mindmeld_lfd.study import person_study, reciprocal_person
from mindmeld_lfd.study.person_study import Person
from mindmeld_lfd.study.reciprocal_runner import PAYLOAD_FIELDS, ROUND_EVENT
from mindmeld_lfd.study.surveys import SyntheticRespondent
from mindmeld_lfd.teachers import Population, Truth
from mindmeld_lfd.web.protocol_inputs import StudyOptions, load_inputs
from mindmeld_lfd.web.protocols import make_protocol

STUDY = "reciprocal-study"


def _rounds(store, participant):
    events = store.events(STUDY)
    mine = events[(events["participant"] == participant) & (events["kind"] == ROUND_EVENT)]
    return [json.loads(p) for p in mine["payload"]]


@pytest.mark.slow
def test_people_rounds_are_stored_as_the_simulated_study_stores_them_and_report_reads_them(
    make_client, task_set, model_and_coach, tmp_path
):
    from mindmeld_lfd.analysis import reciprocal as stats
    from mindmeld_lfd.analysis.reciprocal_report import write_reciprocal_report
    from mindmeld_lfd.analysis.study import from_store

    model_dir, coach_file = model_and_coach
    client, links, store, truth, model, coach, round_tasks = reciprocal_client(make_client, task_set, model_and_coach)
    for i, link in enumerate(links):
        name = link["participant"]
        result, close = run_over_socket(client, link["token"], Population(3, seed=9).teacher(i, truth))
        assert close["code"] == 1000 and result.complete
        condition = store.participant(STUDY, name)[0].condition_order[0]
        simulated = run_rounds(Population(3, seed=9).teacher(i, truth), name, round_tasks, model, coach,
                               reciprocal_person.COACH_CONDITION[condition], rounds=2, seed=0)  # fmt: skip
        rounds = _rounds(store, name)
        # every round, the last one included, with the simulated runner's payload fields
        assert [r["round"] for r in rounds] == [1, 2]
        assert all(set(r) == set(PAYLOAD_FIELDS) for r in rounds)
        for stored, row in zip(rounds, simulated.rounds.to_dict("records"), strict=True):
            for field in ("epsilon_over_under", "epsilon_delay", "amortized_epsilon_over_under", "dtw_over_under",
                          "dtw_delay"):  # fmt: skip
                assert stored[field] == pytest.approx(row[field]), field
            assert stored["quartile_over_under"] == row["quartile_over_under"]
            assert stored["message"] == (row["message"] if isinstance(row["message"], str) else None)
            assert stored["true_log_gain"] is None  # people: no true style
        assert rounds[1]["message"] is None  # no feedback after the last round
        # the feedback of round 1 was computed from the epsilon stored for round 1
        events = store.events(STUDY)
        feedback = events[(events["participant"] == name) & (events["kind"] == "feedback")]
        assert len(feedback) == 1
        spoken = json.loads(feedback["payload"].iloc[0])
        assert spoken["epsilon"]["over_under"] == rounds[0]["epsilon_over_under"]
        assert spoken["message"] == rounds[0]["message"]
        embeddings = store.embeddings(STUDY)
        mine = embeddings[embeddings["participant"] == name].set_index("source")["vector"]
        assert sorted(mine.index) == ["round 1", "round 1 amortized", "round 2", "round 2 amortized"]
        np.testing.assert_allclose(mine["round 2"], simulated.rounds["w"].iloc[1], rtol=1e-6)
    tables = from_store(store, STUDY)
    frame = stats.rounds_frame(tables.participants, tables.events, tables.embeddings)
    assert len(frame) == 3 * 2 and frame["w"].notna().all() and frame["dtw_over_under"].notna().all()
    summary = write_reciprocal_report(tables, tmp_path / "report")["reciprocal_study"]
    assert not any("rounds of the study" in s for s in summary["could_not_run"])
    delta = summary["delta_epsilon"]
    assert sorted(delta) == sorted(set(frame["condition"])) and len(delta) >= 2  # the first 3 of a block of 6
    assert all(np.isfinite(v) for v in delta.values())
    made = {p.name.split(".")[0] for p in (tmp_path / "report").rglob("*")}
    assert {"fig2_epsilon_change_over_under", "fig3_dtw_change_over_under"} <= made
    # the stored config says which model and coach gave the feedback
    config = store.study(STUDY).config
    assert config["model_identity"] == model_identity(model_dir)
    assert config["meld_model"] == str(model_dir.resolve()) and config["coach_file"] == str(coach_file.resolve())
    assert config["coach"]["perfect_embedding"] == pytest.approx(list(coach.perfect_embedding_))
    edges = coach.advisor("none", "both").edges_
    assert config["coach"]["quartile_edges"]["over_under"] == pytest.approx(list(edges["over_under"]))
    assert config["questionnaires"] is None  # the package's items
    assert "calibration_participants" in config["coach"]  # the report's line reads it, as for a simulated study


class _Crash(Exception):
    pass


class _CrashingRespondent(SyntheticRespondent):
    """Answers as the synthetic respondent, except ``instrument``: the session is cut off there."""

    def __init__(self, instrument):
        super().__init__(0)
        self.instrument = instrument

    def answer(self, questionnaire, problem=None):
        if questionnaire.instrument == self.instrument:
            raise _Crash(questionnaire.instrument)
        return super().answer(questionnaire, problem)


@pytest.mark.slow
def test_a_resumed_person_writes_no_round_twice_in_an_older_stored_study(task_set, model_and_coach, tmp_path):
    """A study stored before the model and coach were recorded (only tasks, rounds, dimensions) still starts; a
    person cut off after round 1 was stored resumes, and each round is stored once, the last one too."""
    model_dir, coach_file = model_and_coach
    store = StudyStore.create(tmp_path / "study.db")
    old = reciprocal_person.study_record(task_set, STUDY, 0, 2, "over_under")  # what an older app stored
    store.add_study(old)
    options = StudyOptions(meld_model=str(model_dir), coach=str(coach_file), rounds=2)
    inputs = load_inputs(STUDY, STUDY, task_set.config.seed, 0, options)
    protocol = make_protocol(STUDY, store, STUDY, task_set, 0, options, tmp_path, None, inputs)
    assert store.study(STUDY).config == old.config  # kept as stored
    protocol.add(["p001"], None)
    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})
    heard = []

    def person(respondent):
        return Person(Population(3, seed=9).teacher(0, truth), respondent, feedback=lambda k, m: heard.append(k))

    with pytest.raises(_Crash):
        protocol.run("p001", person(_CrashingRespondent("jian_trust:round1")))
    assert [r["round"] for r in _rounds(store, "p001")] == [1] and heard == [1]
    protocol.run("p001", person(SyntheticRespondent(0)))
    assert store.participant(STUDY, "p001")[1] == "complete"
    assert [r["round"] for r in _rounds(store, "p001")] == [1, 2]
    assert heard == [1]  # round 1's feedback was given once
    events = store.events(STUDY)
    assert (events["kind"] == "feedback").sum() == 1
    assert len(store.embeddings(STUDY)) == 4


def test_people_mindmeld_study_config_holds_no_simulated_counts_and_records_its_files(
    task_dir, model_and_coach, tmp_path, monkeypatch, capsys
):
    model_dir, _ = model_and_coach
    items = tmp_path / "lab.json"
    from mindmeld_lfd.analysis.questionnaires import ITEM_FILE_FORMAT, instruments

    lab = {"prior_experience": dict(instruments()["prior_experience"])}
    lab["prior_experience"]["items"] = [{**i, "text": f"Lab {i['id']}.", "placeholder": False}
                                        for i in lab["prior_experience"]["items"]]  # fmt: skip
    items.write_text(json.dumps({"format": ITEM_FILE_FORMAT, "instruments": lab}), encoding="utf-8")
    db = tmp_path / "s" / "study.db"
    args = ("--protocol", "mindmeld-study", "--iterations", 1, "--db", db, "--tasks", task_dir)
    status, _ = serve_in_process(monkeypatch, *args, "--meld-model", model_dir, "--questionnaires", items)
    assert status == 0
    config = StudyStore.open(db).study("mindmeld-study").config
    for key in ("calibration_participants", "test_participants", "oracle_dagger", "teacher_factory"):
        assert key not in config
    assert config["iterations"] == 1 and config["practice_seconds"] == 60.0
    assert config["meld_model"] == str(model_dir.resolve()) and config["model_identity"] == model_identity(model_dir)
    assert config["questionnaires"]["replaced"] == ["prior_experience"]
    assert len(config["questionnaires"]["sha256"]) == 64
    # a restart with the same settings starts; one without the model is refused naming model_identity
    assert serve_in_process(monkeypatch, *args, "--meld-model", model_dir, "--questionnaires", items)[0] == 0
    status, _ = serve_in_process(monkeypatch, *args)
    assert status == 2
    # the questionnaires are compared by the items they ask (later people were asked other items and the stored
    # config kept the first set): the same file elsewhere starts, the package's items are refused, named
    moved = tmp_path / "elsewhere.json"
    moved.write_bytes(items.read_bytes())
    assert serve_in_process(monkeypatch, *args, "--meld-model", model_dir, "--questionnaires", moved)[0] == 0
    capsys.readouterr()
    assert serve_in_process(monkeypatch, *args, "--meld-model", model_dir)[0] == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "questionnaires (stored {'sha256'" in err and "model_identity" not in err


def test_an_older_stored_mindmeld_study_still_starts(task_dir, task_set, model_and_coach, tmp_path, monkeypatch):
    """Stored before: the simulated study's counts and oracle_dagger, no model or questionnaires: kept, restarted."""
    model_dir, _ = model_and_coach
    db = tmp_path / "old" / "study.db"
    db.parent.mkdir()
    options = StudyOptions(iterations=1)
    config = options.study_config("mindmeld-study", 0, task_set.config.seed)
    old = {**person_study.study_config_for_store(config, task_set), "practice_seconds": 60.0}
    assert old["calibration_participants"] == 76 and old["oracle_dagger"] is True
    with StudyStore.create(db) as store:
        store.add_study(StudyRecord("mindmeld-study", "mindmeld", old, 0))
    for extra in ((), ("--meld-model", model_dir)):
        status, _ = serve_in_process(monkeypatch, "--protocol", "mindmeld-study", "--iterations", 1, "--db", db,
                                     "--tasks", task_dir, *extra)  # fmt: skip
        assert status == 0
    assert StudyStore.open(db).study("mindmeld-study").config == old


def test_serve_defaults_coach_to_the_models_coach_json(task_dir, model_and_coach, tmp_path, monkeypatch, capsys):
    model_dir, coach_file = model_and_coach
    bare = tmp_path / "bare"
    shutil.copytree(model_dir, bare)
    (bare / "coach.json").unlink(missing_ok=True)
    db = tmp_path / "n" / "study.db"
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--meld-model", bare, "--db", db,
                                      "--tasks", task_dir)  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and served == [] and err.count("\n") == 1
    assert "needs --coach FILE" in err and str(bare) in err and "coach.json" in err and not db.exists()
    with_coach = tmp_path / "with"
    shutil.copytree(model_dir, with_coach)
    shutil.copy(coach_file, with_coach / "coach.json")
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--meld-model", with_coach, "--db", db,
                                      "--tasks", task_dir)  # fmt: skip
    assert status == 0 and len(served) == 1
    config = StudyStore.open(db).study(STUDY).config
    assert config["coach_file"] == str((with_coach / "coach.json").resolve())


def _raw(url, request: bytes) -> bytes:
    where = urlparse(url)
    with socket.create_connection((where.hostname, where.port), timeout=10) as s:
        s.sendall(request)
        data, end = b"", time.monotonic() + 10
        while b"\r\n\r\n" not in data and time.monotonic() < end:
            data += s.recv(65536)
    return data


def test_a_post_without_a_body_needs_no_content_length(live_server):
    url, _ = live_server
    made = httpx.post(url + "/api/participants", json={"count": 1}, headers=AUTH, trust_env=False)
    name = made.json()["participants"][0]["participant"]
    host = urlparse(url).netloc
    head = f"Host: {host}\r\nAuthorization: Bearer {EXPERIMENTER}\r\nConnection: close\r\n"
    # curl -X POST: no body, no Content-Length
    reply = _raw(url, f"POST /api/participants/{name}/link HTTP/1.1\r\n{head}\r\n".encode())
    assert reply.startswith(b"HTTP/1.1 200"), reply[:200]
    # a body of unknown length (chunked) still needs a Content-Length
    body = b'{"count": 1}'
    chunked = f"POST /api/participants HTTP/1.1\r\n{head}Content-Type: application/json\r\n"
    chunked += "Transfer-Encoding: chunked\r\n\r\n"
    reply = _raw(url, chunked.encode() + f"{len(body):x}\r\n".encode() + body + b"\r\n0\r\n\r\n")
    assert reply.startswith(b"HTTP/1.1 411"), reply[:200]
