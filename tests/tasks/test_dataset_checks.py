"""The unit and sign checks of a lab's calibration data (tasks.checks): each suspicious column is one warning,
simulated data none, and the commands that read a lab's data print them on stderr and go on."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.cli import main
from mindmeld_lfd.tasks.checks import training_notes, unit_warnings
from mindmeld_lfd.tasks.dataset import from_frame
from mindmeld_lfd.teachers import Population, record_calibration


@pytest.fixture(scope="module")
def simulated(task_set) -> pd.DataFrame:
    """12 synthetic people of the default population label the seed-0 calibration tasks (wheel degrees, s)."""
    frame, _ = record_calibration(Population(12, seed=0), task_set)
    return frame


def _warnings(frame: pd.DataFrame) -> list[str]:
    return unit_warnings(from_frame(frame, "lab.parquet"))


def test_simulated_people_give_no_warning_and_no_note(simulated):
    dataset = from_frame(simulated, "lab.parquet")
    assert unit_warnings(dataset) == []
    assert training_notes(dataset, half_width=8) == []


def test_labels_in_radians_against_truth_in_degrees_name_the_ratio_57(simulated):
    frame = simulated.copy()
    frame["label_0"] = np.deg2rad(frame["truth_0"])  # a perfect teacher, recorded in radians
    [message] = _warnings(frame)
    assert message.startswith("lab.parquet: columns 'label_0' and 'truth_0' are on scales 57.3x apart")
    assert "convert 'label_0'" in message
    people = simulated.copy()
    people["label_0"] = np.deg2rad(people["label_0"])  # the people's own labels: their spread is not the truth's
    ratio = people["truth_0"].std() / people["label_0"].std()
    assert 40 < ratio < 80
    [message] = _warnings(people)
    assert f"scales {ratio:.3g}x apart" in message


def test_a_spread_ratio_of_up_to_10_is_no_warning(simulated):
    frame = simulated.copy()
    frame["label_0"] = frame["truth_0"] / 9.0  # an extreme under-corrector, still one unit
    assert _warnings(frame) == []
    frame["label_0"] = frame["truth_0"] / 11.0
    assert len(_warnings(frame)) == 1


def test_sign_flipped_labels_are_named_for_every_participant_who_has_them(simulated):
    frame = simulated.copy()
    frame["label_0"] *= -1
    [message] = _warnings(frame)
    assert "column 'label_0' is negatively correlated with 'truth_0' for 12 of 12 participant(s)" in message
    assert "positive = left" in message
    one = simulated.copy()
    person = sorted(one["participant"].unique())[3]
    mine = one["participant"] == person
    one.loc[mine, "label_0"] *= -1
    [message] = _warnings(one)
    assert "for 1 of 12 participant(s)" in message and person in message
    r = np.corrcoef(one.loc[mine, "label_0"], one.loc[mine, "truth_0"])[0, 1]
    assert f"r from {r:.2f} to {r:.2f}" in message


def test_a_value_beyond_the_lock_names_the_column_the_value_and_where(simulated):
    frame = simulated.copy()
    frame.loc[77, "label_0"] = 900.0
    frame.loc[78, "truth_0"] = -541.0
    label, truth = _warnings(frame)
    row = frame.loc[77]
    assert label.startswith("lab.parquet: column 'label_0': 1 value(s) beyond the steering wheel's lock of ±540")
    assert f"largest 900, participant {row.participant!r}, task {row.task!r}, step {row.step}" in label
    assert "wheel degrees in [-540, 540], positive = left" in label
    assert truth.startswith("lab.parquet: column 'truth_0': 1 value(s)") and "largest -541" in truth
    frame.loc[77, "label_0"], frame.loc[78, "truth_0"] = 540.0, -540.0  # the lock itself is in range
    assert _warnings(frame) == []


@pytest.mark.parametrize(
    ("factor", "shown", "advice"), [(1000.0, "100 s", "divide them by 1000"), (1e-3, "0.0001 s", "convert it to")]
)
def test_a_median_time_step_far_from_seconds_is_a_warning(simulated, factor, shown, advice):
    frame = simulated.copy()
    frame["time"] *= factor
    [message] = _warnings(frame)
    assert message.startswith(f"lab.parquet: column 'time': the median time step is {shown}")
    assert "the simulator steps 0.1 s" in message and advice in message
    frame["time"] = simulated["time"] * 90  # 9 s a step: slow, but seconds
    assert _warnings(frame) == []


def test_time_equal_to_the_step_index_is_a_warning(simulated):
    frame = simulated.copy()
    frame["time"] = frame["step"].astype(float)
    [message] = _warnings(frame)
    assert "column 'time' equals column 'step' in every row" in message


def test_training_notes_name_single_task_people_and_a_window_longer_than_every_task(simulated):
    tasks = sorted(simulated["task"].unique())
    person = sorted(simulated["participant"].unique())[0]
    frame = simulated[(simulated["participant"] != person) | (simulated["task"] == tasks[0])]
    dataset = from_frame(frame, "lab.parquet")
    [note] = training_notes(dataset)
    assert note.startswith(f"lab.parquet: participant(s) {person} have a single task")
    short = from_frame(simulated[simulated.groupby(["participant", "task"]).cumcount() < 21])  # 21 steps a task
    assert training_notes(short, half_width=10) == []  # a window of 21 steps fits a task of 21
    [note] = training_notes(short, half_width=11)
    assert "--half-width 11 makes a window of 23 steps, longer than every task (the longest has 21 steps)" in note
    assert note.endswith("a half-width of at most 10 fits in it")


def test_style_measure_prints_each_warning_once_on_stderr_and_goes_on(simulated, tmp_path, capsys):
    frame = simulated[simulated["participant"].isin(sorted(simulated["participant"].unique())[:3])].copy()
    frame["label_0"] *= -1
    frame["time"] *= 1000
    path = tmp_path / "flipped.csv"
    frame.to_csv(path, index=False)
    assert main(["style", "measure", str(path), "--json"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "warning:" in line]
    assert len(err) == 2
    assert err[0].startswith(f"mindmeld-lfd: warning: {path}: column 'label_0' is negatively correlated")
    assert err[1].startswith(f"mindmeld-lfd: warning: {path}: column 'time'")
