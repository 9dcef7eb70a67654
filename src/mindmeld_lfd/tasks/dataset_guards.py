"""The exchange format's guards before any value is read: the column names (the numbered columns ``label_i``,
``truth_i``, ``corrected_i`` read and checked; the near misses a spreadsheet makes, spaces or capitals around a
name or a semicolon-separated file, told as such) and a file's first bytes against its suffix (a Parquet file
named ``.csv``). :func:`~mindmeld_lfd.tasks.dataset.read_dataset` and ``from_frame`` call them."""

from __future__ import annotations

import re
from pathlib import Path

from mindmeld_lfd.errors import DatasetError

# ASCII digits only (``\d`` would take "label_\u0663" for label_3) and ``\Z``, not ``$`` (which also matches
# before a trailing newline, so "label_0\n" would pass for label_0 and then not be found).
LABEL_COLUMN = re.compile(r"^label_([0-9]+)\Z")
TRUTH_COLUMN = re.compile(r"^truth_([0-9]+)\Z")
CORRECTED_COLUMN = re.compile(r"^corrected_([0-9]+)\Z")


def numbered_columns(columns, pattern, prefix, source) -> list[tuple[int, str]]:
    """The ``(i, name)`` of the columns ``{prefix}_{i}``, sorted by ``i``.

    A number is written as ``str(i)``: ``label_01`` is refused (it would otherwise read as ``label_1`` and
    then not be found under that name), and so are two spellings of one number (``label_1`` and ``label_01``).
    """
    found = [(int(m.group(1)), c) for c in columns if (m := pattern.match(c))]
    by_number: dict[int, list[str]] = {}
    for i, column in found:
        by_number.setdefault(i, []).append(column)
    for i, names in sorted(by_number.items()):
        plain = f"{prefix}_{i}"
        if len(names) > 1:
            raise DatasetError(
                f"{source}: columns {' and '.join(repr(c) for c in names)} both mean {plain}; "
                f"keep one, named {plain!r} (column numbers have no leading zeros)"
            )
        if names[0] != plain:
            raise DatasetError(
                f"{source}: column {names[0]!r}: column numbers are written without leading zeros; rename it {plain!r}"
            )
    return sorted(found)


def check_contiguous(found, prefix, source) -> int:
    indices = [i for i, _ in found]  # distinct (see numbered_columns)
    if indices != list(range(len(indices))):
        present = set(indices)
        missing = next(i for i in range(len(indices) + 1) if i not in present)  # never range(max + 1)
        raise DatasetError(
            f"{source}: column {prefix}_{missing} is missing; {prefix} columns must be "
            f"{prefix}_0 .. {prefix}_{{k-1}} without gaps (found {[c for _, c in found]})"
        )
    return len(indices)


def check_column_names(columns, source) -> None:
    """Column names are distinct text (a frame built in code may have others; a file read by pandas not)."""
    names = list(columns)
    odd = next((c for c in names if not isinstance(c, str)), None)
    if odd is not None:
        raise DatasetError(
            f"{source}: column name {odd!r} ({type(odd).__name__}) is not text; column names must be text "
            f"(participant, task, step, time, label_0, ...)"
        )
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise DatasetError(f"{source}: column {name!r} appears twice; each column must appear once")
        seen.add(name)


def did_you_mean(name: str) -> str:
    return f" (did you mean {name!r}? column names are exact: lower case, no spaces around them)"


def near_miss(name: str, columns) -> str:
    """`` (did you mean 'X'?)`` for a column ``X`` that is ``name`` but for surrounding spaces or letter case
    (a spreadsheet's ``' label_0'`` or ``'Label_0'``); empty when there is none."""
    near = next((c for c in columns if c != name and c.strip().lower() == name), None)
    return "" if near is None else did_you_mean(near)


def check_separator(columns, source: str) -> None:
    """A CSV written with ``;`` (a spreadsheet in a locale whose decimal mark is a comma) or tabs reads as one
    column whose name holds the separator."""
    names = list(columns)
    for separator, what in ((";", "semicolon"), ("\t", "tab")):
        if len(names) == 1 and separator in names[0]:
            raise DatasetError(
                f"{source}: a single column named {names[0][:60]!r}: the file looks {what}-separated; save it "
                f"as CSV with commas between the fields and '.' as the decimal mark, or as Parquet"
            )


def check_content(path: Path, suffix: str) -> None:
    """A Parquet file named ``.csv`` (or a CSV file named ``.parquet``) is told by its first bytes, before a
    reader's own message ("'utf-8' codec can't decode byte 0x80", "Parquet magic bytes not found")."""
    try:
        with path.open("rb") as file:
            head = file.read(4096)
    except OSError:
        return  # the reader below says why
    if suffix == ".csv" and head.startswith(b"PAR1"):
        raise DatasetError(f"{path}: looks like a Parquet file (it starts with PAR1), not CSV; rename it to .parquet")
    if suffix == ".parquet" and head and not head.startswith(b"PAR1"):
        first_line = head.split(b"\n", 1)[0]
        if b"participant" in first_line and b"\x00" not in head:
            raise DatasetError(
                f"{path}: looks like a CSV file (its first line is a header), not Parquet; rename it to .csv"
            )
