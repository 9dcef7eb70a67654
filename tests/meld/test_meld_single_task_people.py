"""People with a single task: evaluate refuses every new one by name (with the file and how to go on), train
notes them on stderr, and a --half-width longer than every task is noted too."""

from __future__ import annotations

import pandas as pd
import pytest
from meld_fixtures import gain_frame

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ModelError
from mindmeld_lfd.meld.evaluate import evaluate
from mindmeld_lfd.tasks.dataset import from_frame


def test_evaluate_names_every_new_participant_with_one_task_and_the_file(tiny_model):
    frame = pd.concat(
        [
            gain_frame({"new_a": 1.1}, tasks=1),
            gain_frame({"new_b": 0.7}, tasks=3),
            gain_frame({"new_c": 1.3}, tasks=1),
        ],
        ignore_index=True,
    )
    with pytest.raises(ModelError) as info:
        evaluate(tiny_model, from_frame(frame, "new_people.parquet"))
    message = str(info.value)
    assert message.startswith("new_people.parquet: a new participant (one the model was not trained on) needs")
    assert "but 2 of 3 have 1: new_a (task_00), new_c (task_00); leave them out of the file" in message
    assert "new_b" not in message


def test_evaluate_of_new_people_with_two_tasks_each_goes_on(tiny_model):
    result = evaluate(tiny_model, from_frame(gain_frame({"new_a": 1.1, "new_b": 0.7}, tasks=2), "new.parquet"))
    assert result.participants["n_scored"].tolist() == [40, 40]  # task_01 of each, task_00 embedded


def test_cli_evaluate_names_the_participant_and_the_file(tmp_path, capsys):
    data, new = tmp_path / "calibration.csv", tmp_path / "new.csv"
    gain_frame(tasks=3, steps=20).to_csv(data, index=False)
    gain_frame({"S16": 1.2}, tasks=1, steps=20).to_csv(new, index=False)
    args = ["train", str(data), "--out", str(tmp_path / "model"), "--epochs", "1", "--quiet", "--half-width", "2"]
    assert main(args) == 0
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "model"), str(new)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"mindmeld-lfd: error: {new}: a new participant") and "1 of 1 has 1: S16 (task_00)" in err


def test_cli_train_notes_a_single_task_person_and_a_window_longer_than_every_task(tmp_path, capsys):
    frame = pd.concat([gain_frame(tasks=3, steps=20), gain_frame({"solo": 1.0}, tasks=1, steps=20)])
    data = tmp_path / "calibration.csv"
    frame.to_csv(data, index=False)
    args = ["train", str(data), "--out", str(tmp_path / "model"), "--epochs", "1", "--quiet", "--half-width", "10"]
    assert main(args) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if line.startswith("mindmeld-lfd: note:")]
    assert len(notes) == 2
    assert notes[0] == (
        f"mindmeld-lfd: note: {data}: participant(s) solo have a single task, so none of theirs is held out to "
        f"watch for overfitting (the others' are); give them 2 or more tasks for that"
    )
    assert "--half-width 10 makes a window of 21 steps, longer than every task (the longest has 20 steps)" in notes[1]
