"""A participant is in-sample only when name and data match the training person (meld/identity.py)."""

import json

import numpy as np
import pandas as pd
import pytest
from meld_fixtures import TINY, gain_frame

from mindmeld_lfd.cli import USAGE_ERROR, main
from mindmeld_lfd.errors import ModelError
from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.meld.evaluate import correct_dataset, evaluate
from mindmeld_lfd.meld.identity import dataset_fingerprints, task_fingerprint
from mindmeld_lfd.tasks.dataset import from_frame

TRAIN_GAINS = {"p001": 0.5, "p002": 0.8, "p003": 1.2, "p004": 1.6}
# new people who reuse the training names (as `simulate` with another seed would): other gains
NEW_GAINS = {"p001": 1.6, "p002": 1.2, "p003": 0.8, "p004": 0.5}


@pytest.fixture(scope="module")
def named_model():
    train = from_frame(gain_frame(TRAIN_GAINS, tasks=4, steps=30), "train.csv")
    return MindMeld(TINY.replace(max_epochs=30, min_epochs=30)).fit(train), train


def test_the_fingerprint_is_of_the_data_bit_for_bit():
    step, time, labels = np.arange(5), np.arange(5) * 0.1, np.ones((5, 1))
    base = task_fingerprint(step, time, labels)
    assert base == task_fingerprint(step.copy(), time.copy(), labels.copy()) and len(base) == 16
    changed = labels.copy()
    changed[2, 0] = np.nextafter(1.0, 2.0)
    assert task_fingerprint(step, time, changed) != base
    assert task_fingerprint(step, time + 1e-12, labels) != base


def test_new_people_reusing_training_names_are_never_silently_in_sample(named_model, tmp_path, capsys):
    model, train = named_model
    new = from_frame(gain_frame(NEW_GAINS, tasks=4, steps=30), "new.csv")
    with pytest.raises(ModelError, match=r"participant 'p001' has the name of a training participant but different"):
        evaluate(model, new)
    with pytest.raises(ModelError, match="--new"):
        correct_dataset(model, new)

    as_new = evaluate(model, new, membership="new")
    assert not as_new.participants["in_sample"].any() and as_new.in_sample is None
    # embedded from their own first half: they are corrected well (the gains are in the training range)
    assert as_new.held_out.improvement_mae > 0.5
    wrong = evaluate(model, new, membership="in-sample")
    assert wrong.participants["in_sample"].all()
    # someone else's embedding makes the correction worse than none at all: the reason for the rule
    assert wrong.improvement_mae < 0 < as_new.improvement_mae

    model.save(tmp_path / "model")
    new.table.to_csv(tmp_path / "new.csv", index=False)
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "model"), str(tmp_path / "new.csv")]) == USAGE_ERROR
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'p001'" in err and "--new" in err and "--in-sample" in err
    assert main(["evaluate", str(tmp_path / "model"), str(tmp_path / "new.csv"), "--new", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["participants"]
    assert [r["in_sample"] for r in rows] == [False] * 4 and all(r["n_scored"] == 60 for r in rows)


def test_the_training_data_itself_is_in_sample(named_model, tmp_path):
    model, train = named_model
    result = evaluate(model, train)
    assert result.participants["in_sample"].all() and result.held_out is None
    assert result.participants["n_scored"].tolist() == [120] * 4  # every task scored, none used to embed
    model.save(tmp_path / "m")
    loaded = MindMeld.load(tmp_path / "m")
    assert loaded.fingerprints_ == dataset_fingerprints(train)
    assert evaluate(loaded, train.subset(tasks=["task_00", "task_02"])).participants["in_sample"].all()


def test_training_people_on_new_tasks_need_in_sample(named_model):
    model, _ = named_model
    more = from_frame(gain_frame(TRAIN_GAINS, tasks=6, steps=30), "more.csv").subset(tasks=["task_04", "task_05"])
    with pytest.raises(ModelError, match="task 'task_04'"):
        evaluate(model, more)
    result = evaluate(model, more, membership="in-sample")
    assert result.participants["in_sample"].all() and result.improvement_mae > 0.5


def test_a_model_saved_without_fingerprints_asks_which_rule(named_model, tmp_path):
    model, train = named_model
    model.save(tmp_path / "old")
    meta = json.loads((tmp_path / "old" / "config.json").read_text())
    del meta["fingerprints"]
    (tmp_path / "old" / "config.json").write_text(json.dumps(meta))
    old = MindMeld.load(tmp_path / "old")
    with pytest.raises(ModelError, match="saved without fingerprints"):
        evaluate(old, train)
    assert evaluate(old, train, membership="in-sample").participants["in_sample"].all()


def test_a_given_embedding_is_used_without_the_training_name_check(named_model, tmp_path, capsys):
    """Same-name new people with a given embedding are corrected with it; only the others must match or be --new."""
    model, _ = named_model
    new = from_frame(gain_frame(NEW_GAINS, tasks=4, steps=30), "new.csv")
    given = {p: model.embed(new.subset(participants=[p])).w.tolist() for p in new.participants}
    corrected = correct_dataset(model, new, given)
    # the same people under names the model never saw, with the same embeddings: no name check at all
    renamed = new.table.assign(participant="x_" + new.table["participant"])
    expected = correct_dataset(model, from_frame(renamed, "renamed.csv"), {f"x_{p}": w for p, w in given.items()})
    np.testing.assert_array_equal(corrected.table["corrected_0"], expected.table["corrected_0"])
    # and each is what its own w gives: someone else's w gives other labels
    swapped = correct_dataset(model, new, {**given, "p001": given["p004"]})
    rows = new.table["participant"].to_numpy() == "p001"
    assert not np.allclose(swapped.table["corrected_0"][rows], corrected.table["corrected_0"][rows])
    np.testing.assert_array_equal(swapped.table["corrected_0"][~rows], corrected.table["corrected_0"][~rows])

    # a person without a given embedding is still checked against the training names
    with pytest.raises(ModelError, match=r"participant 'p002' has the name of a training participant but different"):
        correct_dataset(model, new, {"p001": given["p001"]})

    model.save(tmp_path / "model")
    new.table.to_csv(tmp_path / "new.csv", index=False)
    (tmp_path / "w.json").write_text(json.dumps({p: {"w": w} for p, w in given.items()}))
    argv = ["correct", str(tmp_path / "model"), str(tmp_path / "new.csv"), "--out", str(tmp_path / "c.csv")]
    assert main([*argv, "--embeddings", str(tmp_path / "w.json")]) == 0
    written = pd.read_csv(tmp_path / "c.csv")
    np.testing.assert_allclose(written["corrected_0"], corrected.table["corrected_0"], rtol=1e-12)
