"""The Reciprocal MIND MELD study in the app (2 rounds, a tiny model and coach): bots over the socket get the
feedback the simulated study's run_rounds gives for the same labels; forms, trials and events are stored."""

import json

import numpy as np
import pytest
from web_helpers import AUTH, run_over_socket, serve_in_process

from mindmeld_lfd.analysis.questionnaires import ITEM_FILE_FORMAT, instruments, scale_scores
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.reciprocal.coach import Coach
from mindmeld_lfd.reciprocal.rounds import run_rounds
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study import reciprocal_person
from mindmeld_lfd.tasks.dataset import from_frame
from mindmeld_lfd.teachers import Population, Truth
from mindmeld_lfd.teachers.population import simulate_population_calibration
from mindmeld_lfd.web.protocol_inputs import StudyOptions

STUDY = "reciprocal-study"
TINY = MindMeldConfig(hidden_size=8, head_size=32, half_width=3, max_epochs=3, min_epochs=3, patience=3,
                      batch_size=256, learning_rate=1e-2, label_scale=(540.0,), action_low=(-540.0,),
                      action_high=(540.0,), progress=False, seed=0)  # fmt: skip


@pytest.fixture(scope="module")
def model_and_coach(task_set, tmp_path_factory):
    folder = tmp_path_factory.mktemp("reciprocal")
    frame, _ = simulate_population_calibration(12, 3, task_set)
    frame = frame[~frame["task"].isin([t.name for t in task_set.practice_tasks])]
    data = from_frame(frame, "population")
    model = MindMeld(TINY).fit(data)
    coach = Coach(starts=2, steps=60).fit(model, data)
    model.save(folder / "model")
    coach.save(folder / "coach.json")
    return folder / "model", folder / "coach.json"


def reciprocal_client(make_client, task_set, model_and_coach, count: int = 3):
    """A client of the 2-round Reciprocal study app on the tiny model and coach with ``count`` participants created,
    and what the simulated rounds of the same people need: (client, links, store, truth, model, coach, round tasks)."""
    model_dir, coach_file = model_and_coach
    options = StudyOptions(meld_model=str(model_dir), coach=str(coach_file), rounds=2)
    client = make_client(protocol=STUDY, study=STUDY, study_options=options)
    links = client.post("/api/participants", json={"count": count}, headers=AUTH).json()["participants"]
    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})
    model, coach = MindMeld.load(model_dir), Coach.load(coach_file)
    round_tasks = [t for t in task_set.tasks if not t.practice]
    return client, links, client.app.state.study.store, truth, model, coach, round_tasks


def test_conditions_are_assigned_in_balanced_blocks(tmp_path):
    store = StudyStore.create(tmp_path / "s.db")
    from mindmeld_lfd.store import StudyRecord

    store.add_study(StudyRecord(STUDY, "reciprocal", {}, 0))
    reciprocal_person.add_participants(store, STUDY, 0, [f"a{i}" for i in range(4)])
    reciprocal_person.add_participants(store, STUDY, 0, [f"b{i}" for i in range(8)])  # a second request continues
    people = store.participants(STUDY)
    conditions = [store.participant(STUDY, p)[0].condition_order[0] for p in people["participant"]]
    first, second = conditions[:6], conditions[6:]
    assert sorted(first) == sorted(second) == sorted(["cooperative", "adversarial", "no_feedback"] * 2)


@pytest.mark.slow
def test_bots_take_the_reciprocal_study_and_hear_what_run_rounds_says(make_client, task_set, model_and_coach, tmp_path):
    client, links, store, truth, model, coach, round_tasks = reciprocal_client(make_client, task_set, model_and_coach)
    for i, link in enumerate(links):
        result, close = run_over_socket(client, link["token"], Population(3, seed=9).teacher(i, truth))
        assert close["code"] == 1000 and result.complete and result.trials_saved == 4 + 2 * 12
        record, _ = store.participant(STUDY, link["participant"])
        condition = record.condition_order[0]
        # the simulated study's rounds for the same person (no practice tasks there: they change no state)
        simulated = run_rounds(Population(3, seed=9).teacher(i, truth), link["participant"], round_tasks, model,
                               coach, reciprocal_person.COACH_CONDITION[condition], rounds=2, seed=0,
                               measure_style=False)  # fmt: skip
        expected = simulated.rounds["message"].iloc[0]
        assert result.feedback == [expected]
        if condition == "no_feedback":
            assert expected is None
        else:
            assert isinstance(expected, str) and len(expected) > 10
        events = store.events(STUDY)
        mine = events[(events["participant"] == link["participant"]) & (events["kind"] == "feedback")]
        payload = json.loads(mine["payload"].iloc[0])
        assert len(mine) == 1 and payload["round"] == 1 and payload["message"] == expected
        assert payload["epsilon"]["over_under"] == pytest.approx(simulated.rounds["epsilon_over_under"].iloc[0])
        ticks = store.ticks(STUDY, participant=link["participant"])
        round2 = ticks[ticks["iteration"] == 2].sort_values(["task", "tick"])["label"].to_numpy()
        sim2 = simulated.labels[simulated.labels["round"] == 2].sort_values(["task", "step"])["label_0"].to_numpy()
        np.testing.assert_array_equal(round2, sim2)
    trials = store.trials(STUDY)
    assert len(trials) == 3 * 28 and set(trials["iteration"]) == {0, 1, 2}
    surveys = store.surveys(STUDY)
    per = surveys.groupby("participant")["instrument"].unique().map(sorted).to_dict()
    for link in links:
        record, status = store.participant(STUDY, link["participant"])
        c = record.condition_order[0]
        assert status == "complete"
        assert per[link["participant"]] == sorted(["demographics", "prior_experience", "jian_trust:round1",
                                                   "jian_trust:round2", "fluency:round1", "fluency:round2",
                                                   f"nasa_tlx:{c}", f"godspeed:{c}"])  # fmt: skip
    # Hoffman's fluency after every round: 3 items each on the 7-point scale, scored per round
    fluency = surveys[surveys["instrument"].str.startswith("fluency:")]
    assert fluency.groupby(["participant", "instrument"])["item"].apply(sorted).map(tuple).unique().tolist() == [
        ("f1", "f2", "f3")
    ]
    assert len(fluency) == 3 * 2 * 3 and fluency["value"].between(1, 7).all()
    scores = scale_scores(surveys)
    rounds = scores[scores["scale"] == "fluency"]
    assert sorted(rounds["condition"].unique()) == ["round1", "round2"] and rounds["score"].notna().all()


@pytest.mark.slow
def test_bot_runs_the_reciprocal_study_against_a_real_server(task_dir, model_and_coach, tmp_path):
    import subprocess

    from web_helpers import EXPERIMENTER, Server, command, environment

    model_dir, coach_file = model_and_coach
    # a lab's item file: its own prior-experience wording and a 4-item fluency scale; the bots must answer what the
    # server asks (f4 too), not their own copy of the package's items
    lab = {name: dict(instruments()[name]) for name in ("prior_experience", "fluency")}
    lab["prior_experience"]["items"] = [{**i, "text": f"Lab item {i['id']}.", "placeholder": False}
                                        for i in lab["prior_experience"]["items"]]  # fmt: skip
    lab["fluency"]["items"] = [*lab["fluency"]["items"], {"id": "f4", "text": "Lab item f4.", "reversed": True}]
    lab["fluency"]["scales"] = {"fluency": {"items": ["f1", "f2", "f3", "f4"]}}
    (tmp_path / "lab.json").write_text(json.dumps({"format": ITEM_FILE_FORMAT, "instruments": lab}), encoding="utf-8")
    server = Server(tmp_path / "study.db", task_dir, 1000)
    server.args = (*server.args, "--protocol", STUDY, "--meld-model", model_dir, "--coach", coach_file, "--rounds", 2,
                   "--questionnaires", tmp_path / "lab.json")  # fmt: skip
    server.start(timeout=120)
    try:
        run = subprocess.run(
            command("bot", "--url", server.url, "--participants", 3, "--protocol", STUDY, "--token", EXPERIMENTER,
                    "--tasks", task_dir, "--timeout", 300),  # fmt: skip
            env=environment(), capture_output=True, text=True, timeout=400,
        )  # fmt: skip
    finally:
        server.stop()
    assert run.returncode == 0, run.stderr
    assert "placeholder" not in server.process.stderr.read()  # the lab file gave every item a wording
    summary = json.loads(run.stdout)
    assert summary["complete"] == 3 and summary["trials_saved"] == 3 * 28 and summary["surveys"] == 3 * 8
    surveys = StudyStore.open(tmp_path / "study.db").surveys(STUDY)
    fluency = surveys[surveys["instrument"].str.startswith("fluency:")]
    assert sorted(fluency["instrument"].unique()) == ["fluency:round1", "fluency:round2"]
    assert fluency.groupby(["participant", "instrument"]).size().tolist() == [4] * 6
    assert [len(b["feedback"]) for b in summary["bots"]] == [1, 1, 1]
    missing = subprocess.run(
        command("serve", "--db", tmp_path / "x.db", "--tasks", task_dir, "--protocol", STUDY),
        env=environment(), capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert missing.returncode == 2 and "needs --meld-model DIR and --coach FILE" in missing.stderr


def _refused(monkeypatch, capsys, task_dir, db, model, coach, named, reason) -> None:
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--meld-model", model, "--coach", coach,
                                      "--db", db, "--tasks", task_dir)  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and served == []
    assert err.startswith("mindmeld-lfd: error: ") and err.count("\n") == 1
    assert str(named) in err and reason in err
    assert not db.exists() and not db.parent.exists()


def test_serve_refuses_a_bad_meld_model_before_it_makes_a_store(task_dir, tmp_path, monkeypatch, capsys):
    """A --meld-model that is no model: status 2, one line naming it, no database file (nor its folder) left."""
    not_a_model = tmp_path / "cal.csv"
    not_a_model.write_text("participant,task,step,label\np1,c1,0,0.0\n", encoding="utf-8")
    _refused(monkeypatch, capsys, task_dir, tmp_path / "new" / "study.db", not_a_model, tmp_path / "coach.json",
             not_a_model, "not a MIND MELD model directory")  # fmt: skip


@pytest.mark.slow
def test_serve_refuses_a_bad_coach_before_it_makes_a_store(task_dir, model_and_coach, tmp_path, monkeypatch, capsys):
    """A --coach that is no coach file, or one of another embedding space than --meld-model's: status 2, one line
    naming it, no database left; the model's own coach starts the server."""
    model_dir, coach_file = model_and_coach
    db = tmp_path / "new" / "study.db"
    not_a_coach = tmp_path / "cal.csv"
    not_a_coach.write_text("participant,task,step,label\np1,c1,0,0.0\n", encoding="utf-8")
    _refused(monkeypatch, capsys, task_dir, db, model_dir, not_a_coach, not_a_coach, "not valid JSON")
    missing = tmp_path / "missing.json"  # serve has no --calibration: the line must not offer it
    _refused(monkeypatch, capsys, task_dir, db, model_dir, missing, missing,
             "no coach file; `mindmeld-lfd train DATA --out MODEL --semantic` writes one beside the model")  # fmt: skip
    data = json.loads(coach_file.read_text(encoding="utf-8"))  # a coach of a 3-dimensional space; the model has 2
    data["perfect_embedding"] = [*data["perfect_embedding"], 0.0]
    data["normals"] = {d: [*normal, 0.0] for d, normal in data["normals"].items()}
    (tmp_path / "coach3.json").write_text(json.dumps(data), encoding="utf-8")
    _refused(monkeypatch, capsys, task_dir, db, model_dir, tmp_path / "coach3.json", tmp_path / "coach3.json",
             "fitted in a 3-dimensional embedding space")  # fmt: skip
    status, served = serve_in_process(monkeypatch, "--protocol", STUDY, "--meld-model", model_dir, "--coach",
                                      coach_file, "--db", db, "--tasks", task_dir)  # fmt: skip
    assert status == 0 and len(served) == 1 and db.is_file()
