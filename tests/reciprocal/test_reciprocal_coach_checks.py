"""The coach belongs to one model, is fitted on that model's training data, and never advises from NaN, from
infinity or from labels that show nothing along a dimension."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
import torch
from reciprocal_fixtures import STYLES, styled_frame

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.meld.model_files import model_identity
from mindmeld_lfd.reciprocal.boundaries import StyleBoundary
from mindmeld_lfd.reciprocal.calibration_participants import calibration_embeddings
from mindmeld_lfd.reciprocal.coach import Coach
from mindmeld_lfd.reciprocal.coach_files import COACH_FILE
from mindmeld_lfd.reciprocal.feedback import QuartileAdvisor, direction_of, load_messages, quartile_of
from mindmeld_lfd.reciprocal.perfect import PerfectDemonstrator
from mindmeld_lfd.reciprocal.rounds import run_rounds
from mindmeld_lfd.tasks.dataset import from_frame


@pytest.fixture(scope="module")
def folders(styled_model, styled_coach, tmp_path_factory):
    """``model`` (with the coach written beside it, as `train --semantic` leaves it) and ``other``: the same
    network with other weights, as a retrained model in the same folder would have."""
    root = tmp_path_factory.mktemp("coach_identity")
    styled_model.save(root / "model")
    styled_coach.save(root / "model")
    other = MindMeld.load(root / "model")
    with torch.no_grad():
        other.network_.embeddings.add_(0.5)
    other.save(root / "other")
    styled_frame().to_csv(root / "calibration.csv", index=False)
    return root


def test_a_coach_file_beside_another_model_is_refused(folders, styled_coach, capsys):
    root = folders
    loaded = Coach.load(root / "model")
    assert loaded.model_identity_ == model_identity(root / "model")
    assert set(loaded.model_identity_) == {"config.json", "weights.pt"}
    assert loaded.epsilon([0.3, -0.4]) == pytest.approx(styled_coach.epsilon([0.3, -0.4]), abs=1e-12)

    shutil.copy(root / "model" / COACH_FILE, root / "other" / COACH_FILE)  # a coach.json copied in
    with pytest.raises(ModelError) as refused:
        Coach.load(root / "other")
    message = str(refused.value)
    assert str(root / "other" / COACH_FILE) in message and str(root / "other" / "weights.pt") in message
    assert "--semantic" in message and "--calibration" in message
    with pytest.raises(ModelError, match="coach of another model"):
        Coach.load(root / "model" / COACH_FILE, model=root / "other")
    with pytest.raises(ModelError, match="coach of another model"):
        Coach.load(root / "model" / COACH_FILE, model=MindMeld.load(root / "other"))
    with pytest.raises(ModelError, match="fitted on another model"):
        loaded.save(root / "other")  # a coach is not written beside a model it was not fitted on
    assert json.loads((root / "other" / COACH_FILE).read_text())["model"] == loaded.model_identity_  # unchanged

    capsys.readouterr()
    assert main(["coach", str(root / "other"), str(root / "calibration.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: error:") and len(err.strip().splitlines()) == 1
    assert "coach.json" in err and "weights.pt" in err


def test_a_coach_file_written_before_the_identity_was_kept_is_used_with_a_warning(folders, capsys):
    root = folders
    old = root / "old_model"
    shutil.copytree(root / "model", old)
    data = json.loads((old / COACH_FILE).read_text())
    del data["model"], data["left_out"]
    (old / COACH_FILE).write_text(json.dumps(data))
    capsys.readouterr()
    coach = Coach.load(old)
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: warning:") and str(old / COACH_FILE) in err and "--semantic" in err
    assert coach.model_identity_ is None and coach.left_out_ == {"over_under": {}, "delay": {}}
    assert coach.epsilon([0.3, -0.4]) == Coach.load(root / "model").epsilon([0.3, -0.4])


def test_a_model_refitted_in_memory_has_no_identity_until_it_is_saved(folders, styled_dataset):
    root = folders
    model = MindMeld.load(root / "model")
    assert model.identity_ == model_identity(root / "model")
    # a short fit: other weights than the folder's
    model.config = model.config.replace(max_epochs=1, min_epochs=1, patience=1, style_coupling=model.coupling_)
    model.fit(styled_dataset)
    assert model.identity_ is None
    coach = Coach(starts=1, steps=5).fit(model, styled_dataset)
    assert coach.model_identity_ is None and coach.to_dict()["model"] is None
    # as `train --semantic` does: the coach is fitted, then the model and the coach are written into one folder
    model.save(root / "refitted")
    coach.save(root / "refitted")
    assert Coach.load(root / "refitted").model_identity_ == model.identity_ == model_identity(root / "refitted")
    assert model.identity_ != model_identity(root / "model")


def _serve_reciprocal(coach, model, db) -> list[str]:
    return ["serve", "--protocol", "reciprocal-study", "--port", "0", "--db", str(db), "--coach", str(coach),
            "--meld-model", str(model)]  # fmt: skip


def test_serve_refuses_a_coach_of_another_model_than_the_one_it_serves(folders, tmp_path, monkeypatch, capsys):
    """The coach file is checked against --meld-model, not the model folder it lies in: one line naming both files,
    status 2, no database written (the refusal comes before the task set is built or a store opened)."""
    import mindmeld_lfd.tasks.calibration as calibration

    def not_reached(*args, **kwargs):
        raise AssertionError("the coach was not refused before the task set is built")

    monkeypatch.setattr(calibration, "build_task_set", not_reached)  # minutes of label oracle otherwise
    monkeypatch.setenv("MINDMELD_LFD_CACHE", str(tmp_path / "cache"))  # where a traceback would go
    root = folders
    db = tmp_path / "new" / "study.db"
    capsys.readouterr()
    assert main(_serve_reciprocal(root / "model" / COACH_FILE, root / "other", db)) == 2
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: error: ") and err.count("\n") == 1
    assert str(root / "model" / COACH_FILE) in err and str(root / "other" / "weights.pt") in err
    assert "coach of another model" in err and str(root / "other" / COACH_FILE) in err  # the coach to give
    assert not db.parent.exists()

    # a coach file that does not say which model it is of, and of another embedding space: the one error line only
    old = json.loads((root / "model" / COACH_FILE).read_text())
    del old["model"]
    wide = {**old, "perfect_embedding": [*old["perfect_embedding"], 0.0]}
    wide["normals"] = {d: [*normal, 0.0] for d, normal in old["normals"].items()}
    (tmp_path / "wide.json").write_text(json.dumps(wide))
    assert main(_serve_reciprocal(tmp_path / "wide.json", root / "model", db)) == 2
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: error: ") and err.count("\n") == 1 and "3-dimensional" in err
    assert not db.parent.exists()


def test_a_coach_file_that_does_not_say_its_model_is_served_with_one_warning_line(folders, tmp_path, capsys):
    from mindmeld_lfd.web.protocol_inputs import StudyOptions, load_inputs

    root = folders
    old = json.loads((root / "model" / COACH_FILE).read_text())
    del old["model"]
    (tmp_path / "old.json").write_text(json.dumps(old))
    capsys.readouterr()
    options = StudyOptions(meld_model=str(root / "model"), coach=str(tmp_path / "old.json"))
    inputs = load_inputs("reciprocal-study", "reciprocal-study", 0, 0, options)
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: warning: ") and err.count("\n") == 1
    assert str(tmp_path / "old.json") in err and str(root / "model") in err
    assert inputs.coach.model_identity_ is None and inputs.model.identity_ == model_identity(root / "model")


def test_coach_says_the_data_files_words_for_a_person_whose_labels_show_no_timing(folders, tmp_path, capsys):
    still_frame().to_csv(tmp_path / "still.csv", index=False)
    capsys.readouterr()
    argv = ["coach", str(folders / "model"), str(tmp_path / "still.csv"), "--participants", "p_still", "--json"]
    assert main([*argv, "--dimensions", "both"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    said = load_messages()["no_information"]["delay"]
    assert row["delay_quartile"] is None and row["message"].endswith(" " + said)
    assert main([*argv, "--dimensions", "delay"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["message"] == said


def test_calibration_embeddings_take_a_training_embedding_only_when_name_and_data_match(styled_model):
    frame = styled_frame()
    same = calibration_embeddings(styled_model, from_frame(frame, "same.csv"))
    assert all(np.array_equal(same[p], styled_model.embeddings_[p]) for p in STYLES)

    changed = frame.copy()
    rows = changed["participant"] == "p_over"
    changed.loc[rows, "label_0"] = changed.loc[rows, "label_0"] / 1.45 * 0.55  # p_over's name, an under-corrector
    changed = from_frame(changed, "changed.csv")
    with pytest.raises(ModelError) as refused:
        calibration_embeddings(styled_model, changed)
    assert "'p_over'" in str(refused.value) and "training data" in str(refused.value)
    assert "--new" not in str(refused.value)  # evaluate's option, not the coach's
    with pytest.raises(ModelError, match="training data"):
        Coach(starts=1, steps=1).fit(styled_model, changed)

    new = calibration_embeddings(styled_model, changed.subset(participants=["p_over", "p_one"]), membership="new")
    embedded = styled_model.embed(changed.subset(participants=["p_over"])).w
    assert np.array_equal(new["p_over"], embedded)
    # the embedding of p_over's name with an under-corrector's labels lies on the under-correctors' side
    under = styled_model.embeddings_["p_under_late"]
    over = styled_model.embeddings_["p_over"]
    assert np.linalg.norm(new["p_over"] - under) < np.linalg.norm(new["p_over"] - over)

    stranger = from_frame(styled_frame({"p_stranger": (1.2, 0), **STYLES}), "stranger.csv")
    with pytest.raises(ModelError, match="'p_stranger' not among the model's 8 training participants"):
        calibration_embeddings(styled_model, stranger)


def test_a_coach_leaves_out_the_tasks_its_model_was_not_trained_on(styled_model, styled_coach):
    """The demo trains on twelve of its sixteen tasks (the practice ones are left out) and writes all sixteen:
    fitting the coach on that file must use the trained tasks and say which it left out."""
    with_practice = from_frame(styled_frame(tasks=8), "with_practice.csv")  # tasks 0-5 as trained, 6-7 never seen
    coach = Coach(starts=2, steps=150).fit(styled_model, with_practice)
    assert coach.untrained_tasks_ == ["task_06", "task_07"]
    assert any("task_06, task_07" in note and "not trained on them" in note for note in coach.notes())
    np.testing.assert_array_equal(coach.perfect_embedding_, styled_coach.perfect_embedding_)
    assert coach.calibration_epsilon_ == styled_coach.calibration_epsilon_  # styles measured on the trained tasks
    assert styled_coach.untrained_tasks_ == [] and not any("not trained" in n for n in styled_coach.notes())

    only_untrained = with_practice.subset(tasks=["task_06", "task_07"])  # nothing left to match: refused as before
    with pytest.raises(ModelError, match="training data"):
        Coach(starts=1, steps=1).fit(styled_model, only_untrained)


def test_nan_and_infinity_never_become_advice(styled_coach):
    for w in ([np.nan, 0.0], np.array([np.inf, 0.0]), [0.0, -np.inf]):
        with pytest.raises(ModelError, match="not finite"):
            styled_coach.advise(w)
        with pytest.raises(ModelError, match="not finite"):
            styled_coach.epsilon(w)
    advisor = QuartileAdvisor("cooperative").fit({"over_under": [0.1, 0.2, 0.3, 0.4]})
    for bad in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(ModelError, match="finite"):
            advisor.advise({"over_under": bad})
        with pytest.raises(ModelError, match="finite"):
            advisor.advise({"over_under": 0.1}, previous={"over_under": bad})
        with pytest.raises(ModelError, match="finite"):
            quartile_of(bad, [0.175, 0.25, 0.325])
        with pytest.raises(ModelError, match="finite"):
            direction_of(bad, "over_under")
        with pytest.raises(ModelError, match="quartile edges"):
            quartile_of(0.2, [0.175, bad, 0.325])
        with pytest.raises(ModelError, match="not finite"):
            QuartileAdvisor("cooperative").fit({"over_under": [0.1, 0.2, 0.3, 0.4, bad]})
    # finite numbers are advised as before: 0.35 is above the 75 % edge (0.325) of the four
    advice = advisor.advise({"over_under": -0.35}).dimensions["over_under"]
    assert (advice.quartile, advice.direction) == (4, "under")
    assert advisor.advise({"over_under": 0.2}).dimensions["over_under"].quartile == 2


def still_frame() -> pd.DataFrame:
    """The fixture's people and ``p_still``, who never moves the wheel (all labels 0)."""
    still = styled_frame({"p_still": (0.0, 0)})
    return pd.concat([styled_frame(), still], ignore_index=True)


@pytest.fixture(scope="module")
def still_coach(styled_model):
    return Coach(starts=2, steps=150).fit(styled_model, from_frame(still_frame(), "still.csv"), membership="in-sample")


def test_people_without_a_timing_measure_are_left_out_of_the_delay_quartiles(still_coach):
    coach = still_coach
    assert set(coach.left_out_["delay"]) == {"p_still"} and coach.left_out_["over_under"] == {}
    assert "no delay" in coach.left_out_["delay"]["p_still"]
    assert set(coach.calibration_epsilon_["delay"]) == set(STYLES)
    assert set(coach.calibration_epsilon_["over_under"]) == {*STYLES, "p_still"}
    eight = np.abs([coach.calibration_epsilon_["delay"][p] for p in STYLES])
    edges = coach.advisor("none", "delay").edges_["delay"]
    assert edges == pytest.approx(np.quantile(eight, [0.25, 0.5, 0.75]), abs=1e-12)
    (note,) = coach.notes()
    assert "1 calibration participant(s) left out of the delay boundary" in note and "p_still" in note
    again = Coach.from_dict(json.loads(json.dumps(coach.to_dict())))
    assert again.left_out_ == coach.left_out_ and again.notes() == coach.notes()


def test_a_person_whose_labels_show_no_timing_gets_no_timing_advice(styled_model, still_coach):
    data = from_frame(still_frame(), "still.csv")
    rows = still_coach.advise_participants(styled_model, data, ["p_still", "p_over"], dimensions="both")
    still, over = rows
    fields = {"participant", "epsilon_over_under", "quartile", "direction", "message", "epsilon_delay"}
    assert set(still) == set(over) == fields | {"delay_quartile", "delay_direction", "note"}
    assert (still["epsilon_delay"], still["delay_quartile"], still["delay_direction"]) == (None, None, None)
    assert "no delay" in still["note"] and still["message"].endswith(load_messages()["no_information"]["delay"])
    assert "early" not in still["message"].replace("early or late", "")  # no timing advice, only that none is known
    assert still["quartile"] in (1, 2, 3, 4) and still["direction"] in ("over", "under")
    assert over["note"] is None and over["delay_direction"] == "late" and over["direction"] == "over"
    assert over["epsilon_delay"] == pytest.approx(still_coach.epsilon(styled_model.embed(
        data.subset(participants=["p_over"])).w)["delay"], abs=1e-12)  # fmt: skip
    json.dumps(rows, allow_nan=False)  # valid JSON: no NaN anywhere
    over_under_only = still_coach.advise_participants(styled_model, data, ["p_still"])[0]
    assert load_messages()["no_information"]["delay"] not in over_under_only["message"]  # only what was asked about


def test_seeds_outside_0_to_2_32_are_refused(styled_model, styled_dataset):
    for seed in (2**32, 2**40, 2**64, -1, True, 1.0):
        with pytest.raises(ConfigError, match=r"0\.\.4294967295"):
            PerfectDemonstrator(seed=seed)
        with pytest.raises(ConfigError, match=r"0\.\.4294967295"):
            StyleBoundary(seed=seed)
        with pytest.raises(ConfigError, match=r"Coach.seed must be a whole number in 0\.\.4294967295"):
            Coach(seed=seed).fit(styled_model, styled_dataset)
        with pytest.raises(ConfigError, match=r"run_rounds seed"):
            run_rounds(None, "p", [], styled_model, None, "cooperative", seed=seed)
    largest = PerfectDemonstrator(starts=2, steps=5, seed=2**32 - 1).fit(styled_model, styled_dataset)
    assert largest.seed == 2**32 - 1 and np.isfinite(largest.perfect_embedding_).all()
