"""The full MIND MELD study in the app (tiny: 1 iteration, a fast policy): bots through consent, questionnaires,
practice drive, calibration, demonstration and the three conditions; resume mid-condition equals no cut."""

import json

import numpy as np
import pytest
from web_helpers import AUTH, run_over_socket, serve_in_process

from mindmeld_lfd.analysis.questionnaires import scale_scores
from mindmeld_lfd.study.surveys import SyntheticRespondent, questionnaire
from mindmeld_lfd.web.bot import bot_teachers, scene_oracles
from mindmeld_lfd.web.protocol_inputs import StudyOptions

STUDY = "mindmeld-study"
TINY = StudyOptions(iterations=1, policy_epochs=1, policy_min_updates=10, meld_epochs=2, time_limit=3.0,
                    practice_seconds=2.0)  # fmt: skip


def _create(client, count, group):
    response = client.post("/api/participants", json={"count": count, "group": group}, headers=AUTH)
    assert response.status_code == 201, response.text
    return response.json()["participants"]


def _study_client(make_client, tmp_path, name, **options):
    return make_client(db=str(tmp_path / name / "study.db"), protocol=STUDY, study=STUDY,
                       study_options=options.pop("study_options", TINY), **options)  # fmt: skip


@pytest.fixture(scope="module")
def teachers(task_set):
    return bot_teachers(3, 5, task_set, oracle=scene_oracles())


@pytest.fixture
def full_study(make_client, tmp_path, teachers):
    (tmp_path / "a").mkdir()
    client = _study_client(make_client, tmp_path, "a")
    links = _create(client, 2, "calibration") + _create(client, 1, "test")
    results = []
    for link, teacher in zip(links, teachers):
        result, close = run_over_socket(client, link["token"], teacher)
        assert close["code"] == 1000, close
        results.append(result)
    return client, links, results


@pytest.mark.slow
def test_bots_complete_the_full_study_with_every_trial_and_questionnaire(full_study, task_set):
    client, links, results = full_study
    store = client.app.state.study.store
    assert [r.complete for r in results] == [True] * 3
    trials = store.trials(STUDY)
    per = trials.groupby(["participant", "kind", "condition"]).size().to_dict()
    for p in ("p001", "p002"):  # the calibration group: practice drive + 16 tasks
        assert per[(p, "calibration", "none")] == 16 and per[(p, "demonstration", "none")] == 1
        assert len(trials[trials["participant"] == p]) == 17
    t = "p003"
    assert per[(t, "calibration", "none")] == 16
    assert per[(t, "demonstration", "none")] == 2  # practice drive + initial demonstration
    assert per[(t, "demonstration", "bc")] == 1
    assert per[(t, "rollout", "dagger")] == 1 and per[(t, "rollout", "mindmeld")] == 1
    assert all(per[(t, "evaluation", c)] == 1 for c in ("bc", "dagger", "mindmeld"))
    assert len(trials[trials["participant"] == t]) == 24 == results[2].trials_saved
    # MIND MELD's corrections a + d_hat filled into every person's non-practice calibration ticks (H1 reads them)
    ticks = store.ticks(STUDY, kind="calibration")
    practice = ticks["task"].isin([task.name for task in task_set.practice_tasks])
    assert set(ticks.loc[~practice, "participant"]) == {"p001", "p002", t}
    assert ticks.loc[~practice, "corrected"].notna().all() and ticks.loc[practice, "corrected"].isna().all()
    assert np.abs(ticks.loc[~practice, "corrected"] - ticks.loc[~practice, "label"]).max() > 1.0
    # the conditions ran in the participant's counterbalanced order
    record, status = store.participant(STUDY, t)
    assert status == "complete" and sorted(record.condition_order) == ["bc", "dagger", "mindmeld"]
    evaluations = trials[(trials["participant"] == t) & (trials["kind"] == "evaluation")].sort_values("started_at")
    assert tuple(evaluations["condition"]) == record.condition_order
    # questionnaires: stored as the respondent answered, scored by the analysis layer
    surveys = store.surveys(STUDY)
    mine = surveys[surveys["participant"] == t]
    instruments = set(mine["instrument"])
    assert instruments == {"demographics", "prior_experience"} | {
        f"{b}:{c}" for b in ("jian_trust", "nasa_tlx", "godspeed") for c in ("bc", "dagger", "mindmeld")
    }
    assert len(mine) == 2 + 16 + 3 * (12 + 6 + 10)
    expected = SyntheticRespondent(0).answer(questionnaire("nasa_tlx:dagger"))
    got = mine[mine["instrument"] == "nasa_tlx:dagger"].set_index("item")["value"].to_dict()
    assert got == {k: float(v) for k, v in expected.items()}
    scores = scale_scores(surveys)
    post = scores[(scores["participant"] == t) & scores["condition"].notna()]
    assert len(post) == 3 * 4 and post["score"].notna().all()  # trust, workload, likeability, intelligence
    tlx = post[(post["scale"] == "workload") & (post["condition"] == "dagger")]["score"].iloc[0]
    assert tlx == pytest.approx(np.mean(list(expected.values())))
    # consent is an event; policies pi_0 and each condition's final one are saved with their SHA-256
    events = store.events(STUDY)
    consent = events[(events["kind"] == "consent") & (events["participant"] == t)]
    assert len(consent) == 1 and json.loads(consent["payload"].iloc[0])["agree"] is True
    policies = store.policies(STUDY)
    assert sorted(zip(policies["condition"], policies["iteration"])) == [
        ("bc", 1), ("dagger", 1), ("mindmeld", 1), ("none", 0)
    ]  # fmt: skip
    progress = {p["participant"]: p for p in client.get("/api/participants", headers=AUTH).json()["participants"]}
    assert (progress[t]["done"], progress[t]["total"], progress[t]["group"]) == (24, 24, "test")
    assert (progress["p001"]["done"], progress["p001"]["total"]) == (17, 17)


@pytest.mark.slow
def test_a_cut_in_a_condition_resumes_there_and_teaches_the_same_policies(full_study, make_client, tmp_path, teachers):
    reference, _, _ = full_study
    ref_store = reference.app.state.study.store
    meld = tmp_path / "a" / f"{STUDY}-files" / "meld"
    assert (meld / "complete").is_file()
    (tmp_path / "b").mkdir()
    from dataclasses import replace

    client = _study_client(make_client, tmp_path, "b", study_options=replace(TINY, meld_model=str(meld)))
    links = _create(client, 2, "calibration") + _create(client, 1, "test")  # same names and order as in "a"
    store = client.app.state.study.store
    practice_and_calibration = 20 + sum(t.rollout.length for t in task_set_of(client).tasks)
    result, close = run_over_socket(
        client, links[2]["token"], teachers[2], stop_after_ticks=practice_and_calibration + 45
    )
    assert close is None and not result.complete
    done = len(store.trials(STUDY, participant="p003"))
    assert 18 <= done < 24  # cut after the initial demonstration, inside the conditions
    result, close = run_over_socket(client, links[2]["token"], teachers[2])
    assert close["code"] == 1000 and result.complete
    assert result.trials_saved == 24 - done  # nothing recorded twice, nothing skipped
    key = ["kind", "condition", "iteration", "task", "tick"]
    a = ref_store.ticks(STUDY, participant="p003").sort_values(key).reset_index(drop=True)
    b = store.ticks(STUDY, participant="p003").sort_values(key).reset_index(drop=True)
    assert len(a) == len(b) > 0
    for column in ("x", "y", "label", "optimal"):
        np.testing.assert_array_equal(a[column].to_numpy(), b[column].to_numpy())
    ours = store.policies(STUDY).set_index(["condition", "iteration"])["sha256"].to_dict()
    theirs = ref_store.policies(STUDY).set_index(["condition", "iteration"])["sha256"].to_dict()
    theirs = {k: v for k, v in theirs.items() if k in ours}
    assert len(ours) == 4 and ours == theirs


def task_set_of(client):
    return client.app.state.study.task_set


def _until(ws, kind, limit=50):
    for _ in range(limit):
        message = ws.receive_json()
        if message["type"] == kind:
            return message
    raise AssertionError(f"no {kind} message in {limit}")


def test_questionnaire_answers_are_validated_and_stored_whole(make_client, tmp_path):
    (tmp_path / "q").mkdir()
    client = _study_client(make_client, tmp_path, "q")
    token = _create(client, 1, "calibration")[0]["token"]
    store = client.app.state.study.store
    with client.websocket_connect(f"/ws?token={token}") as ws:
        assert ws.receive_json()["protocol"] == STUDY
        assert "pseudonym" in _until(ws, "consent_form")["text"]
        ws.send_json({"type": "consent", "agree": True})
        survey = _until(ws, "survey")
        assert survey["questionnaire"]["instrument"] == "demographics" and survey["problem"] is None
        refused = {
            "age 12": ({"age": 12, "gender": "female"}, "'age' must be from 18 to 99"),
            "a missing item": ({"age": 30}, "'gender'"),
            "an unknown item": ({"age": 30, "gender": "male", "shoe": 44}, "unknown item(s) ['shoe']"),
            "a choice not offered": ({"age": 30, "gender": "robot"}, "must be one of"),
            "a fraction of a year": ({"age": 30.5, "gender": "male"}, "whole number"),
        }
        for answers, problem in refused.values():
            ws.send_json({"type": "answers", "instrument": "demographics", "answers": answers})
            again = _until(ws, "survey")
            assert again["questionnaire"]["instrument"] == "demographics" and problem in again["problem"]
        assert store.surveys(STUDY).empty  # nothing of a refused answer set was written
        ws.send_json({"type": "answers", "instrument": "demographics", "answers": {"age": 30, "gender": "male"}})
        assert _until(ws, "survey_saved")["instrument"] == "demographics"
        prior = _until(ws, "survey")["questionnaire"]
        assert prior["instrument"] == "prior_experience" and len(prior["items"]) == 16
        assert (prior["min"], prior["max"]) == (1, 5)
        answers = {item["id"]: 3 for item in prior["items"]}
        ws.send_json({"type": "answers", "instrument": "prior_experience", "answers": {**answers, "game1": 6}})
        assert "'game1' must be from 1 to 5" in _until(ws, "survey")["problem"]
        ws.send_json({"type": "answers", "instrument": "jian_trust:bc", "answers": answers})  # not the form shown
        close = ws.receive()
        while close["type"] != "websocket.close":
            close = ws.receive()
        assert close["code"] == 1008 and "form shown is 'prior_experience'" in close["reason"]
    surveys = store.surveys(STUDY)
    assert surveys.set_index("item")["response"].to_dict() == {"age": "30", "gender": "male"}
    # a reconnect is not asked the answered form again: it resumes at the prior-experience scales
    with client.websocket_connect(f"/ws?token={token}") as ws:
        assert _until(ws, "survey")["questionnaire"]["instrument"] == "prior_experience"
        ws.send_text('{"type": "answers", "instrument": "prior_experience", "answers": {"game1": NaN}}')
        close = ws.receive()
        assert close["type"] == "websocket.close" and close["code"] == 1007
    for bad in ('{"type": "answers", "instrument": "prior_experience", "answers": [1, 2]}',
                '{"type": "answers", "instrument": "prior_experience", "answers": {"' + "k" * 40 + '": 1}}',
                '{"type": "consent", "agree": "yes"}'):  # fmt: skip
        with client.websocket_connect(f"/ws?token={token}") as ws:
            _until(ws, "survey")
            ws.send_text(bad)
            close = ws.receive()
            assert close["type"] == "websocket.close" and close["code"] == 1007, bad
    assert len(store.surveys(STUDY)) == 2


def test_a_participant_who_declines_is_stopped_and_stays_stopped(make_client, tmp_path):
    (tmp_path / "d").mkdir()
    client = _study_client(make_client, tmp_path, "d")
    token = _create(client, 1, "test")[0]["token"]
    store = client.app.state.study.store
    for attempt in range(2):
        with client.websocket_connect(f"/ws?token={token}") as ws:
            _until(ws, "hello")
            if attempt == 0:
                _until(ws, "consent_form")
                ws.send_json({"type": "consent", "agree": False})
            assert _until(ws, "notice")["step"] == "declined"
            close = ws.receive()
            assert close["type"] == "websocket.close" and close["code"] == 1000
    events = store.events(STUDY)
    assert events["kind"].tolist().count("consent") == 1
    assert store.trials(STUDY).empty and store.surveys(STUDY).empty


def test_serve_refuses_a_bad_meld_model_at_start_before_it_makes_a_store(task_dir, tmp_path, monkeypatch, capsys):
    """A --meld-model that is no model is a usage error at start-up (not after the calibration group has run):
    status 2, one line naming the file; no new database, and an existing one is left as it was."""
    from mindmeld_lfd.store import StudyStore

    not_a_model = tmp_path / "cal.csv"
    not_a_model.write_text("participant,task,step,label\np1,c1,0,0.0\n", encoding="utf-8")
    db = tmp_path / "new" / "study.db"
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--meld-model", not_a_model, "--db", db,
                                      "--tasks", task_dir)  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and served == []
    assert err.startswith("mindmeld-lfd: error: ") and err.count("\n") == 1
    assert f"{not_a_model}: not a MIND MELD model directory" in err
    assert not db.parent.exists()
    cases = (
        (("--protocol", STUDY, "--policy-epochs", 0), "--policy-epochs must be an integer >= 1"),  # before the store
        (("--meld-model", not_a_model), "--meld-model is for --protocol mindmeld-study"),  # with calibration
        # an option of another protocol would be ignored: the study would run without the setting typed
        (("--iterations", 6), "--iterations: for --protocol mindmeld-study, and this app runs --protocol "
                              "mindmeld-calibration"),
        (("--protocol", "reciprocal-study", "--meld-epochs", 5, "--practice-seconds", 9),
         "--meld-epochs, --practice-seconds: for --protocol mindmeld-study, and this app runs --protocol "
         "reciprocal-study"),
        (("--protocol", STUDY, "--rounds", 3), "--rounds: for --protocol reciprocal-study"),
        (("--dimensions", "both"), "--dimensions: for --protocol reciprocal-study"),
        (("--coach", "c.json"), "--coach: for --protocol reciprocal-study"),
    )  # fmt: skip
    for options, named in cases:
        status, served = serve_in_process(monkeypatch, *options, "--db", db, "--tasks", task_dir)
        err = capsys.readouterr().err
        assert status == 2 and served == [] and err.count("\n") == 1 and named in err and not db.parent.exists()
    existing = tmp_path / "old" / "study.db"
    StudyStore.create(existing).close()
    before = {p.name: p.read_bytes() for p in existing.parent.iterdir()}
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--meld-model", tmp_path / "missing",
                                      "--db", existing, "--tasks", task_dir)  # fmt: skip
    assert status == 2 and served == [] and "missing: not a MIND MELD model directory" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in existing.parent.iterdir()} == before


def test_the_same_answers_sent_twice_are_taken_once_and_the_connection_stays(make_client, tmp_path):
    """A double click: consent and a questionnaire's answers sent again after the server took them (and showed
    the next form) are ignored -- stored once, the socket kept; other answers to an answered form still 1008."""
    (tmp_path / "twice").mkdir()
    client = _study_client(make_client, tmp_path, "twice")
    token = _create(client, 1, "calibration")[0]["token"]
    store = client.app.state.study.store
    consent = {"type": "consent", "agree": True}
    demographics = {"type": "answers", "instrument": "demographics", "answers": {"age": 41, "gender": "female"}}
    with client.websocket_connect(f"/ws?token={token}") as ws:
        _until(ws, "consent_form")
        ws.send_json(consent)
        assert _until(ws, "survey")["questionnaire"]["instrument"] == "demographics"  # the consent was taken
        ws.send_json(consent)  # again, while the demographics form is shown
        ws.send_json(demographics)
        assert _until(ws, "survey_saved")["instrument"] == "demographics"
        ws.send_json(demographics)  # again, after it was stored
        prior = _until(ws, "survey")["questionnaire"]
        assert prior["instrument"] == "prior_experience"
        ws.send_json(demographics)  # and again, while the next form is shown
        ws.send_json({"type": "answers", "instrument": "prior_experience",
                      "answers": {item["id"]: 2 for item in prior["items"]}})  # fmt: skip
        assert _until(ws, "survey_saved")["instrument"] == "prior_experience"
        assert _until(ws, "trial")["task"] == "practice_drive"  # the session went on
        ws.send_json({**demographics, "answers": {"age": 42, "gender": "female"}})  # not a repeat: other answers
        close = ws.receive()
        while close["type"] != "websocket.close":
            close = ws.receive()
        assert close["code"] == 1008 and "answers to 'demographics'" in close["reason"]
    surveys = store.surveys(STUDY)
    assert surveys.groupby("instrument").size().to_dict() == {"demographics": 2, "prior_experience": 16}
    assert surveys[surveys["instrument"] == "demographics"].set_index("item")["response"].to_dict() == {
        "age": "41", "gender": "female"
    }  # fmt: skip
    assert store.events(STUDY)["kind"].tolist().count("consent") == 1
