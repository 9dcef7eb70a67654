"""The calibration dataset exchange format: lossless round trips and row/column-naming validation errors."""

from __future__ import annotations

import string

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mindmeld_lfd.errors import DatasetError
from mindmeld_lfd.tasks.dataset import from_frame, label_columns, read_dataset, truth_columns, write_dataset


def make_frame(
    k: int = 1,
    truth: bool = True,
    states: bool = False,
    participants=("p01", "p02"),
    tasks=("task_05", "task_06"),
    steps: int = 4,
    seed: int = 0,
) -> pd.DataFrame:
    """A small hand-made long-form table, rows in (participant, task, step) order."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in participants:
        for t in tasks:
            for s in range(steps):
                row = {"participant": p, "task": t, "step": s, "time": 0.1 * s}
                row.update({c: float(rng.uniform(-540, 540)) for c in label_columns(k)})
                if truth:
                    row.update({c: float(rng.uniform(-540, 540)) for c in truth_columns(k)})
                if states:
                    row.update({"state_x": float(rng.normal()), "state_heading": float(rng.normal())})
                rows.append(row)
    return pd.DataFrame(rows)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("truth", [True, False])
@pytest.mark.parametrize("states", [True, False])
def test_round_trip_is_lossless(tmp_path, suffix, k, truth, states):
    frame = make_frame(k=k, truth=truth, states=states)
    original = from_frame(frame)
    path = write_dataset(original, tmp_path / f"labels{suffix}")
    back = read_dataset(path)
    pd.testing.assert_frame_equal(back.table, original.table, check_exact=True)
    assert back.k == k
    assert back.has_truth is truth
    assert back.state_columns == (["state_x", "state_heading"] if states else [])
    assert back.participants == ["p01", "p02"]
    sequences = list(back.sequences())
    assert len(sequences) == 4
    assert sequences[0].labels.shape == (4, k)
    assert (sequences[0].truth is None) is (not truth)
    np.testing.assert_array_equal(sequences[0].labels, frame.loc[:3, label_columns(k)].to_numpy())


def test_truth_may_be_empty_for_one_participant(tmp_path):
    frame = make_frame(k=2)
    frame.loc[frame["participant"] == "p02", truth_columns(2)] = np.nan
    back = read_dataset(write_dataset(frame, tmp_path / "labels.csv"))
    assert back.participant_has_truth("p01") and not back.participant_has_truth("p02")
    assert not back.has_truth
    assert [s.truth is None for s in back.sequences()] == [False, False, True, True]


def test_blocks_in_any_order_come_back_sorted():
    frame = make_frame()
    blocks = [frame.iloc[i : i + 4] for i in range(0, len(frame), 4)][::-1]  # p02/task_06 first
    reordered = pd.concat(blocks, ignore_index=True)
    pd.testing.assert_frame_equal(from_frame(reordered).table, from_frame(frame).table, check_exact=True)


def test_shuffled_steps_within_a_task_are_refused():
    frame = make_frame().sample(frac=1.0, random_state=3).reset_index(drop=True)
    with pytest.raises(DatasetError, match=r"row \d+, column '(step|time)'"):
        from_frame(frame)


# Names that pandas reads as missing by default must stay names.
_names = st.text(alphabet=string.ascii_letters + string.digits + "_-", min_size=1, max_size=8) | st.sampled_from(
    ["NA", "nan", "null", "None", "N/A"]
)
_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=25, deadline=None)
@given(
    participants=st.lists(_names, min_size=1, max_size=3, unique=True),
    k=st.integers(1, 3),
    steps=st.integers(1, 5),
    data=st.data(),
)
def test_round_trip_hypothesis(tmp_path_factory, participants, k, steps, data):
    """Any finite floats and names survive Parquet and CSV bit for bit."""
    rows = []
    for p in participants:
        times = np.cumsum(data.draw(st.lists(st.floats(1e-6, 10.0), min_size=steps, max_size=steps)))
        step_numbers = np.cumsum(data.draw(st.lists(st.integers(1, 1000), min_size=steps, max_size=steps)))
        for s in range(steps):
            row = {"participant": p, "task": "t", "step": int(step_numbers[s]), "time": float(times[s])}
            row.update({c: data.draw(_finite) for c in label_columns(k) + truth_columns(k)})
            row["state_speed"] = data.draw(_finite)
            rows.append(row)
    original = from_frame(pd.DataFrame(rows))
    folder = tmp_path_factory.mktemp("rt")
    for suffix in (".parquet", ".csv"):
        back = read_dataset(write_dataset(original, folder / f"d{suffix}"))
        pd.testing.assert_frame_equal(back.table, original.table, check_exact=True)


# ------------------------------------------------------------ validation errors
def _write_csv(tmp_path, frame: pd.DataFrame, name: str = "bad.csv"):
    path = tmp_path / name
    frame.to_csv(path, index=False)
    return path


def _error(path) -> str:
    with pytest.raises(DatasetError) as info:
        read_dataset(path)
    return str(info.value)


def test_missing_column_names_file_and_column(tmp_path):
    path = _write_csv(tmp_path, make_frame().drop(columns=["time"]))
    message = _error(path)
    assert str(path) in message and "'time'" in message


def test_missing_label_column_in_the_middle(tmp_path):
    path = _write_csv(tmp_path, make_frame(k=3).drop(columns=["label_1"]))
    message = _error(path)
    assert str(path) in message and "label_1" in message


def test_nan_names_file_row_and_column(tmp_path):
    frame = make_frame(k=2)
    frame.loc[6, "label_1"] = np.nan
    message = _error(_write_csv(tmp_path, frame))
    assert str(tmp_path / "bad.csv") in message and "row 7" in message and "'label_1'" in message


def test_non_increasing_step_names_file_row_and_column(tmp_path):
    frame = make_frame()
    frame.loc[1, "step"], frame.loc[2, "step"] = 2, 1  # p01/task_05 steps 0, 2, 1, 3
    path = _write_csv(tmp_path, frame)
    message = _error(path)
    assert str(path) in message and "row 3" in message and "'step'" in message
    assert "1 does not increase (previous row of the task, row 2, has 2)" in message and "np." not in message


def test_non_increasing_time_within_a_task_names_file_row_and_column(tmp_path):
    frame = make_frame()
    frame.loc[3, "time"] = 0.1  # equals row 2's time (0.1)
    path = _write_csv(tmp_path, frame)
    message = _error(path)
    assert str(path) in message and "row 4" in message and "'time'" in message
    assert "'p01'" in message and "'task_05'" in message


def test_time_may_restart_in_the_next_task(tmp_path):
    frame = make_frame()
    assert (frame.loc[4, "time"] < frame.loc[3, "time"]) and frame.loc[4, "task"] != frame.loc[3, "task"]
    assert len(read_dataset(_write_csv(tmp_path, frame)).table) == len(frame)


def test_mixed_k_names_file_and_columns(tmp_path):
    frame = make_frame(k=3).drop(columns=["truth_2"])
    path = _write_csv(tmp_path, frame)
    message = _error(path)
    assert str(path) in message and "mixed k" in message and "3 label" in message and "2 truth" in message


def test_duplicate_rows_name_file_and_row(tmp_path):
    frame = make_frame()
    frame = pd.concat([frame.iloc[:6], frame.iloc[5:6], frame.iloc[6:]], ignore_index=True)
    path = _write_csv(tmp_path, frame)
    message = _error(path)
    assert str(path) in message and "row 7" in message and "duplicate" in message and "step 1" in message


def test_non_numeric_value_names_file_row_column_and_value(tmp_path):
    frame = make_frame(k=2).astype({"label_0": object})
    frame.loc[9, "label_0"] = "left"
    path = _write_csv(tmp_path, frame)
    message = _error(path)
    assert str(path) in message and "row 10" in message and "'label_0'" in message and "'left'" in message


def test_non_numeric_state_value(tmp_path):
    frame = make_frame(states=True).astype({"state_x": object})
    frame.loc[0, "state_x"] = "fast"
    message = _error(_write_csv(tmp_path, frame))
    assert "row 1" in message and "'state_x'" in message


def test_partial_truth_within_a_task_names_row_and_column(tmp_path):
    frame = make_frame(k=1)
    frame.loc[2, "truth_0"] = np.nan
    message = _error(_write_csv(tmp_path, frame))
    assert "row 3" in message and "'truth_0'" in message


def test_parquet_errors_name_the_parquet_file(tmp_path):
    frame = make_frame()
    frame.loc[0, "time"] = np.nan
    path = tmp_path / "bad.parquet"
    frame.to_parquet(path, index=False)
    message = _error(path)
    assert str(path) in message and "row 1" in message and "'time'" in message


@pytest.mark.parametrize("name", ["NA", "nan", "null", "None"])
def test_csv_keeps_names_that_look_missing(tmp_path, name):
    frame = make_frame(participants=(name,), tasks=(name,))
    back = read_dataset(write_dataset(frame, tmp_path / "labels.csv"))
    assert back.participants == [name] and back.tasks() == [name]


def test_csv_empty_participant_is_an_error(tmp_path):
    frame = make_frame().astype({"participant": object})
    frame.loc[5, "participant"] = ""
    message = _error(_write_csv(tmp_path, frame))
    assert "row 6" in message and "'participant'" in message


def test_unknown_suffix_and_missing_file(tmp_path):
    assert "no such file" in _error(tmp_path / "none.csv")
    (tmp_path / "labels.txt").write_text("participant\n")
    assert ".txt" in _error(tmp_path / "labels.txt")


def test_subset_takes_a_single_name_as_a_one_element_list():
    dataset = from_frame(make_frame(participants=("p01", "p02", "p10"), tasks=("task_05", "task_06")))
    one = dataset.subset(participants="p10")
    assert one.participants == ["p10"] and len(one.table) == 8
    assert dataset.subset(tasks="task_06").tasks() == ["task_06"]
    both = dataset.subset(participants="p01", tasks="task_05")
    assert both.participants == ["p01"] and both.tasks() == ["task_05"]
    with pytest.raises(DatasetError, match=r"unknown participant\(s\) p99; known: p01, p02, p10"):
        dataset.subset(participants="p99")
    with pytest.raises(DatasetError, match=r"subset\(participants=...\) takes a name or a list of names, got int 7"):
        dataset.subset(participants=7)


@pytest.mark.parametrize(
    "column, value, shown",
    [("label_0", np.nan, "nan"), ("time", np.inf, "inf"), ("truth_0", -np.inf, "-inf"), ("step", 1.5, "1.5")],
)
def test_value_errors_print_plain_numbers(column, value, shown):
    frame = make_frame().astype({"step": float})
    frame.loc[6, column] = value
    with pytest.raises(DatasetError) as info:
        from_frame(frame, "bad.csv")
    message = str(info.value)
    assert f"bad.csv: row 7, column '{column}': {shown}" in message and "np." not in message


def test_a_boolean_value_is_printed_plainly():
    frame = make_frame()
    frame["state_x"] = False
    with pytest.raises(DatasetError) as info:
        from_frame(frame, "bad.csv")
    message = str(info.value)
    assert "row 1, column 'state_x': False is a boolean" in message and "np." not in message
