"""Numbered column names (label_i, truth_i, corrected_i) are read exactly as written, or refused by name."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import DatasetError
from mindmeld_lfd.tasks.dataset import from_frame


def _frame(columns: list[str], steps: int = 6) -> pd.DataFrame:
    """Key columns plus the given value columns; value column c holds ``10 * (c's position) + step``."""
    frame = pd.DataFrame(
        {"participant": "p01", "task": "task_01", "step": np.arange(steps), "time": 0.1 * np.arange(steps)}
    )
    for n, column in enumerate(columns):
        frame[column] = 10.0 * n + np.arange(steps)
    return frame


def _cli_error(tmp_path, capsys, frame: pd.DataFrame, name: str = "labels.csv") -> str:
    """``style measure`` on the frame written to ``name``: exit 2 and exactly one line on stderr."""
    path = tmp_path / name
    if name.endswith(".csv"):
        frame.to_csv(path, index=False)
    else:
        frame.to_parquet(path, index=False)
    assert main(["style", "measure", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "internal error" not in err
    assert str(path) in err
    return err


@pytest.mark.parametrize(
    "columns, odd, plain",
    [
        # label_01 alone used to be read as label_1 and refused as "mixed k: 2 label columns but 1 truth"
        (["label_0", "truth_0", "label_01"], "label_01", "label_1"),
        # label_01 with truth_01 used to pass the checks and end in KeyError: 'label_1' (exit 1)
        (["label_0", "truth_0", "label_01", "truth_01"], "label_01", "label_1"),
        (["label_0", "label_1", "truth_0", "truth_01"], "truth_01", "truth_1"),
        (["label_00", "truth_0"], "label_00", "label_0"),
        (["label_0", "truth_0", "corrected_00"], "corrected_00", "corrected_0"),
    ],
)
def test_a_leading_zero_in_a_column_number_is_refused_with_the_plain_name(tmp_path, capsys, columns, odd, plain):
    err = _cli_error(tmp_path, capsys, _frame(columns))
    assert f"column '{odd}': column numbers are written without leading zeros; rename it '{plain}'" in err
    assert "mixed k" not in err


@pytest.mark.parametrize("prefix", ["label", "truth"])
def test_two_spellings_of_one_column_number_are_refused(tmp_path, capsys, prefix):
    """label_1 and label_01 used to end in IndexError: list index out of range (exit 1)."""
    err = _cli_error(tmp_path, capsys, _frame(["label_0", "truth_0", f"{prefix}_1", f"{prefix}_01"]))
    assert f"columns '{prefix}_1' and '{prefix}_01' both mean {prefix}_1; keep one, named '{prefix}_1'" in err


def test_the_plain_names_still_read_as_k_columns():
    dataset = from_frame(_frame(["label_0", "label_1", "truth_0", "truth_1", "corrected_0", "corrected_1"]))
    assert dataset.k == 2 and dataset.truth_columns == ["truth_0", "truth_1"]
    np.testing.assert_array_equal(dataset.table["label_1"], 10.0 + np.arange(6))
    np.testing.assert_array_equal(dataset.table["corrected_1"], 50.0 + np.arange(6))


def test_a_huge_column_number_names_the_first_gap_at_once():
    """The first missing number was found in set(range(max + 1)): 10**20 numbers for this name."""
    with pytest.raises(DatasetError) as info:
        from_frame(_frame(["label_0", "label_2", "label_99999999999999999999"]), "big.csv")
    assert str(info.value).startswith("big.csv: column label_1 is missing; label columns must be label_0 ..")


@pytest.mark.parametrize("name", ["labels.csv", "labels.parquet"])
def test_a_column_written_twice_is_named_as_written(tmp_path, capsys, name):
    """pandas renames a CSV's second label_0 to label_0.1 ("unknown column 'label_0.1'"); pyarrow fails in many lines."""
    path = tmp_path / name
    if name.endswith(".csv"):
        path.write_text("participant,task,step,time,label_0,label_0\np01,t,0,0.0,1.0,2.0\np01,t,1,0.1,1.0,2.0\n")
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrays = [pa.array(v) for v in (["p01"], ["t"], [0], [0.0], [1.0], [2.0])]
        pq.write_table(pa.table(arrays, names=["participant", "task", "step", "time", "label_0", "label_0"]), path)
    assert main(["style", "measure", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.endswith(f"{path}: column 'label_0' appears twice; each column must appear once")


@pytest.mark.parametrize("odd", ["label_\u0663", "label_0\n"])
def test_only_plain_ascii_digits_at_the_end_make_a_column_number(odd):
    """Arabic-Indic three read as label_3 (then KeyError), and $ let "label_0\\n" count as a second label_0."""
    with pytest.raises(DatasetError) as info:
        from_frame(_frame(["label_0", odd]), "odd.csv")
    assert str(info.value).startswith(f"odd.csv: unknown column {odd!r}; allowed are")


def test_a_column_name_that_is_not_text_is_a_dataset_error():
    """A frame built in code: re.match on the int 5 was a TypeError."""
    frame = _frame(["label_0"])
    frame[5] = 1.0
    with pytest.raises(DatasetError, match=r"^made: column name 5 \(int\) is not text; column names must be text"):
        from_frame(frame, "made")


def test_a_duplicate_column_in_a_frame_is_named():
    frame = _frame(["label_0", "label_1"]).rename(columns={"label_1": "label_0"})
    with pytest.raises(DatasetError, match=r"^made: column 'label_0' appears twice"):
        from_frame(frame, "made")
