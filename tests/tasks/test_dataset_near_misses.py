"""Files that nearly are in the exchange format: the error says what the file looks like and what to change."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.errors import DatasetError
from mindmeld_lfd.tasks.dataset import column_span, from_frame, read_dataset


def small_frame(steps: int = 5) -> pd.DataFrame:
    """Two participants, two tasks each, labels a bit off the truth."""
    rows = []
    for p in ("S01", "S02"):
        for t in ("drive-01", "drive-02"):
            for s in range(steps):
                truth = 100.0 * np.sin(0.3 * s)
                rows.append(
                    {
                        "participant": p,
                        "task": t,
                        "step": s,
                        "time": 0.1 * s,
                        "label_0": 1.2 * truth + 3,
                        "truth_0": truth,
                    }
                )
    return pd.DataFrame(rows)


def _error(path_or_frame) -> str:
    with pytest.raises(DatasetError) as info:
        if isinstance(path_or_frame, pd.DataFrame):
            from_frame(path_or_frame, "lab.csv")
        else:
            read_dataset(path_or_frame)
    return str(info.value)


@pytest.mark.parametrize("written", [" label_0", "Label_0", "LABEL_0 "])
def test_a_label_column_off_by_spaces_or_case_is_named(written):
    message = _error(small_frame().rename(columns={"label_0": written}))
    assert message.startswith(f"lab.csv: missing column 'label_0' (did you mean {written!r}?")


@pytest.mark.parametrize("written", ["Participant", " participant", "TIME"])
def test_a_key_column_off_by_spaces_or_case_is_named(written):
    key = written.strip().lower()
    message = _error(small_frame().rename(columns={key: written}))
    assert message.startswith(f"lab.csv: missing column {key!r} (did you mean {written!r}?")


def test_a_truth_column_off_by_case_is_an_unknown_column_with_its_right_name():
    message = _error(small_frame().rename(columns={"truth_0": "Truth_0"}))
    assert message.startswith("lab.csv: unknown column 'Truth_0' (did you mean 'truth_0'?")


def test_a_column_nothing_like_a_known_one_has_no_suggestion():
    assert "did you mean" not in _error(small_frame().rename(columns={"label_0": "wheel_deg"}))
    frame = small_frame()
    frame["condition"] = "A"
    assert "did you mean" not in _error(frame)


def test_a_semicolon_separated_csv_is_told(tmp_path):
    path = tmp_path / "excel.csv"
    small_frame().to_csv(path, index=False, sep=";", decimal=",")
    message = _error(path)
    assert message.startswith(f"{path}: a single column named 'participant;task;step;time;label_0;truth_0'")
    assert "looks semicolon-separated" in message and "commas" in message


def test_a_parquet_file_named_csv_and_a_csv_named_parquet_are_told(tmp_path):
    parquet_named_csv, csv_named_parquet = tmp_path / "lab.csv", tmp_path / "lab.parquet"
    small_frame().to_parquet(parquet_named_csv, index=False)
    small_frame().to_csv(csv_named_parquet, index=False)
    assert (
        _error(parquet_named_csv)
        == f"{parquet_named_csv}: looks like a Parquet file (it starts with PAR1), not CSV; rename it to .parquet"
    )
    assert _error(csv_named_parquet).startswith(f"{csv_named_parquet}: looks like a CSV file")
    parquet_named_csv.rename(tmp_path / "right.parquet")
    assert len(read_dataset(tmp_path / "right.parquet").table) == 20


@pytest.mark.parametrize("name", ["", "   "])
@pytest.mark.parametrize("column", ["participant", "task"])
def test_an_empty_name_in_a_parquet_file_is_refused_like_nan(tmp_path, name, column):
    frame = small_frame()
    frame.loc[3, column] = name
    path = tmp_path / "lab.parquet"
    frame.to_parquet(path, index=False)
    assert _error(path) == f"{path}: row 4, column {column!r}: empty; every row needs a {column}"


def test_numbered_columns_are_spelled_without_a_range_for_k_1():
    assert column_span("truth", 1) == "truth_0"
    assert column_span("label", 3) == "label_0..label_2"
