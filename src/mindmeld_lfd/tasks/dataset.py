"""The calibration dataset exchange format: the one reader and writer every layer uses.

A long-form table, one row per (participant, task, step), stored as Parquet
(``.parquet``) or CSV (``.csv``):

============  ======  =========================================================
column        type    meaning
============  ======  =========================================================
participant   str     who gave the labels
task          str     which calibration rollout
step          int     index of the control step, strictly increasing in a task
time          float   seconds, strictly increasing in a task
label_0..     float   the teacher's labels ``a_t`` (k columns, k >= 1)
truth_0..     float   optimal labels ``o_t`` (k columns or none; may be empty
                      (NaN) for a whole participant-task without ground truth)
state_*       float   optional state features
============  ======  =========================================================

In the driving domain labels and truth are steering-wheel degrees in [-540, 540], positive = left, and ``time``
is seconds (DESIGN.md); the reader does not convert units, and :mod:`mindmeld_lfd.tasks.checks` warns about
values that look like another unit or sign. Column names are distinct; the numbered ones (``label_i``, ``truth_i``, ``corrected_i``) are written with
``i`` in plain ASCII digits without leading zeros (``label_1``, not ``label_01``).
Rows of different tasks may come in any order (even interleaved); within a task
they come in step order. Validation errors name the file, the data row (1-based, header excluded) and
the column, and say what was expected. Writing then reading gives back the same
table (same columns, dtypes and values).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import DatasetError
from mindmeld_lfd.tasks import dataset_guards as guards

KEY_COLUMNS = ("participant", "task", "step", "time")
_CSV_MISSING = frozenset({"", "NA", "N/A", "NaN", "nan", "-NaN", "-nan", "NULL", "null", "None", "#N/A", "<NA>"})


def label_columns(k: int) -> list[str]:
    return [f"label_{i}" for i in range(k)]


def truth_columns(k: int) -> list[str]:
    return [f"truth_{i}" for i in range(k)]


def column_span(prefix: str, k: int) -> str:
    """The numbered columns ``prefix_0 .. prefix_{k-1}`` as a message names them (``truth_0`` alone for k = 1)."""
    return f"{prefix}_0" if k == 1 else f"{prefix}_0..{prefix}_{k - 1}"


STATE_COLUMNS = ("state_x", "state_y", "state_heading", "state_speed", "state_wheel", "state_command")
"""The state feature columns a calibration rollout gives each row: pose, speed, wheel and the robot's command."""


def task_rows(participant: str, task: str, rollout, labels: np.ndarray) -> pd.DataFrame:
    """One participant's labels ``a_t`` (wheel degrees, one per step) on one calibration task's ``rollout``
    (a :class:`~mindmeld_lfd.tasks.rollout.CalibrationRollout`) as exchange-format rows (not yet validated):
    the keys, ``label_0``, the optimal ``truth_0`` and the :data:`STATE_COLUMNS`."""
    return pd.DataFrame(
        {
            "participant": participant,
            "task": task,
            "step": rollout.step.astype(np.int64),
            "time": rollout.time.astype(float),
            "label_0": np.asarray(labels, dtype=float),
            "truth_0": rollout.optimal_label.astype(float),
            "state_x": rollout.pose[:, 0],
            "state_y": rollout.pose[:, 1],
            "state_heading": rollout.pose[:, 2],
            "state_speed": rollout.speed,
            "state_wheel": rollout.wheel,
            "state_command": rollout.command,
        }
    )


@dataclass(frozen=True)
class Sequence:
    """One participant's labels on one task, as arrays (``labels``/``truth`` are ``(T, k)``)."""

    participant: str
    task: str
    step: np.ndarray
    time: np.ndarray
    labels: np.ndarray
    truth: np.ndarray | None
    states: np.ndarray | None


@dataclass(frozen=True)
class CalibrationDataset:
    """A validated exchange-format table, sorted by participant, task and step.

    Build one with :func:`read_dataset` or :func:`from_frame`; never mutate ``table``.
    """

    table: pd.DataFrame
    k: int
    source: str = "<memory>"

    @property
    def label_columns(self) -> list[str]:
        return label_columns(self.k)

    @property
    def truth_columns(self) -> list[str]:
        return [c for c in truth_columns(self.k) if c in self.table.columns]

    @property
    def state_columns(self) -> list[str]:
        return [c for c in self.table.columns if c.startswith("state_")]

    @property
    def has_truth(self) -> bool:
        """Whether every row has optimal labels (needed for training and evaluation)."""
        cols = self.truth_columns
        return bool(cols) and not self.table[cols].isna().any().any()

    @property
    def participants(self) -> list[str]:
        return sorted(self.table["participant"].unique().tolist())

    def tasks(self, participant: str | None = None) -> list[str]:
        """Task names in sorted order (of one participant, or of all)."""
        table = self.table if participant is None else self.table[self.table["participant"] == participant]
        return sorted(table["task"].unique().tolist())

    def participant_has_truth(self, participant: str) -> bool:
        cols = self.truth_columns
        if not cols:
            return False
        rows = self.table[self.table["participant"] == participant]
        return bool(len(rows)) and not rows[cols].isna().any().any()

    def sequences(self) -> Iterator[Sequence]:
        """Every (participant, task) as a :class:`Sequence`, in sorted order."""
        truth_cols, state_cols = self.truth_columns, self.state_columns
        for (participant, task), rows in self.table.groupby(["participant", "task"], sort=True):
            truth = rows[truth_cols].to_numpy(float) if truth_cols else None
            if truth is not None and np.isnan(truth).all():
                truth = None
            yield Sequence(
                str(participant),
                str(task),
                rows["step"].to_numpy(np.int64),
                rows["time"].to_numpy(float),
                rows[self.label_columns].to_numpy(float),
                truth,
                rows[state_cols].to_numpy(float) if state_cols else None,
            )

    def subset(self, participants=None, tasks=None) -> CalibrationDataset:
        """Rows of the given participants and/or tasks (unknown names raise DatasetError); each is a list of
        names or a single name."""
        mask = np.ones(len(self.table), dtype=bool)
        if participants is not None:
            participants = _names(participants, "participants", self.source)
            unknown = sorted(set(participants) - set(self.participants))
            if unknown:
                raise DatasetError(
                    f"{self.source}: unknown participant(s) {', '.join(unknown)}; "
                    f"known: {', '.join(self.participants[:10])}"
                    f"{' ...' if len(self.participants) > 10 else ''}"
                )
            mask &= self.table["participant"].isin(participants).to_numpy()
        if tasks is not None:
            tasks = _names(tasks, "tasks", self.source)
            unknown = sorted(set(tasks) - set(self.tasks()))
            if unknown:
                raise DatasetError(
                    f"{self.source}: unknown task(s) {', '.join(unknown)}; known: {', '.join(self.tasks())}"
                )
            mask &= self.table["task"].isin(tasks).to_numpy()
        return CalibrationDataset(self.table[mask].reset_index(drop=True), self.k, self.source)


def _names(names, what: str, source: str) -> list[str]:
    """``names`` (one name, or an iterable of names) as a list of strings."""
    if isinstance(names, str):
        return [names]
    try:
        return [str(n) for n in names]
    except TypeError:
        raise DatasetError(
            f"{source}: subset({what}=...) takes a name or a list of names, got {type(names).__name__} {names!r}"
        ) from None


def _plain(value):
    """A numpy scalar as the Python value it holds (``nan``, not ``np.float64(nan)``), for messages."""
    return value.item() if isinstance(value, np.generic) else value


def from_frame(frame: pd.DataFrame, source: str = "<memory>") -> CalibrationDataset:
    """Validate a table in the exchange format and return it as a :class:`CalibrationDataset`.

    Rows are reported 1-based in the order given (for a file: the data row, header excluded).
    """
    guards.check_column_names(frame.columns, source)
    guards.check_separator(frame.columns, source)
    missing = [c for c in KEY_COLUMNS if c not in frame.columns]
    if missing:
        raise DatasetError(
            f"{source}: missing column {missing[0]!r}{guards.near_miss(missing[0], frame.columns)}; the exchange format "
            f"needs columns {', '.join(KEY_COLUMNS)}, label_0..label_{{k-1}}"
        )
    labels = guards.numbered_columns(frame.columns, guards.LABEL_COLUMN, "label", source)
    truths = guards.numbered_columns(frame.columns, guards.TRUTH_COLUMN, "truth", source)
    guards.numbered_columns(frame.columns, guards.CORRECTED_COLUMN, "corrected", source)
    if not labels:
        raise DatasetError(
            f"{source}: missing column 'label_0'{guards.near_miss('label_0', frame.columns)}; teacher labels go in "
            f"label_0..label_{{k-1}}"
        )
    k = guards.check_contiguous(labels, "label", source)
    if truths:
        kt = guards.check_contiguous(truths, "truth", source)
        if kt != k:
            raise DatasetError(
                f"{source}: mixed k: {k} label columns but {kt} truth columns; "
                f"each label_i needs a truth_i (or no truth columns at all)"
            )
    frame = frame.reset_index(drop=True)
    value_columns = ["step", "time", *label_columns(k)]
    for column in ["participant", "task"]:
        # an empty name (a Parquet file's "", or only spaces) is missing as NaN is
        blank = frame[column].map(lambda v: isinstance(v, str) and not v.strip()).to_numpy(bool)
        bad = frame[column].isna().to_numpy() | blank
        if bad.any():
            raise DatasetError(
                f"{source}: row {int(np.argmax(bad)) + 1}, column {column!r}: empty; every row needs a {column}"
            )
    if len(frame) == 0:
        raise DatasetError(
            f"{source}: no data rows (only a header); the exchange format needs one row per (participant, task, step)"
        )
    out = pd.DataFrame({"participant": frame["participant"].astype(str), "task": frame["task"].astype(str)})
    corrected = [c for c in frame.columns if guards.CORRECTED_COLUMN.match(c)]
    for column in value_columns + [c for _, c in truths] + [c for c in frame.columns if c.startswith("state_")]:
        values = _numbers(frame[column], column, source)
        finite = np.isfinite(values.to_numpy(float))
        # truth may be empty (NaN) for a whole task without ground truth, but never infinite
        bad = ~finite if column in value_columns or column.startswith("state_") else np.isinf(values.to_numpy(float))
        if bad.any():
            row = int(np.argmax(bad))
            raise DatasetError(
                f"{source}: row {row + 1}, column {column!r}: {_plain(values.iloc[row])!r}; expected a finite number"
            )
        out[column] = values.astype(float)
    step = out["step"].to_numpy()
    if not np.all(step == np.round(step)):
        row = int(np.argmax(step != np.round(step)))
        raise DatasetError(f"{source}: row {row + 1}, column 'step': {_plain(step[row])!r} is not an integer")
    out["step"] = out["step"].astype(np.int64)
    extra = [c for c in frame.columns if c not in out.columns and not guards.CORRECTED_COLUMN.match(c)]
    if extra:
        # a name one fix of spaces or case away from a column the table lacks (not a copy of one it has)
        known = {*label_columns(k), *truth_columns(k)} - set(frame.columns)
        meant = [
            c
            for c in extra
            if c.strip().lower() not in frame.columns
            and (c.strip().lower() in known or c.strip().lower().startswith("state_"))
        ]
        column = (meant or extra)[0]
        near = guards.did_you_mean(column.strip().lower()) if meant else ""
        raise DatasetError(
            f"{source}: unknown column {column!r}{near}; allowed are {', '.join(KEY_COLUMNS)}, "
            f"label_*, truth_*, corrected_* and state_* columns"
        )
    for column in corrected:
        out[column] = _numbers(frame[column], column, source).astype(float)

    duplicated = out.duplicated(["participant", "task", "step"]).to_numpy()
    if duplicated.any():
        row = int(np.argmax(duplicated))
        r = out.iloc[row]
        raise DatasetError(
            f"{source}: row {row + 1}: duplicate row for participant {r.participant!r}, "
            f"task {r.task!r}, step {r.step}; each (participant, task, step) must appear once"
        )
    _check_increasing(out, source)
    group = out["participant"] + "\x00" + out["task"]
    if truths:
        tcols = truth_columns(k)
        nan = out[tcols].isna().any(axis=1)
        partial = nan.groupby(group).transform(lambda s: s.any() and not s.all()).to_numpy()
        if partial.any():
            row = int(np.argmax(partial & nan.to_numpy()))
            col = next(c for c in tcols if np.isnan(out[c].iloc[row]))
            raise DatasetError(
                f"{source}: row {row + 1}, column {col!r}: NaN in a task that has truth "
                f"elsewhere; truth must be given at every step of a task or left empty for all"
            )
    order = np.lexsort((out["step"].to_numpy(), out["task"].to_numpy(), out["participant"].to_numpy()))
    table = out.iloc[order].reset_index(drop=True)
    return CalibrationDataset(table, k, source)


def _numbers(column: pd.Series, name: str, source: str) -> pd.Series:
    """The column as floats (NaN where empty); a boolean or a text that is not a number names its row."""
    values = pd.to_numeric(column, errors="coerce")
    is_bool = column.map(lambda v: isinstance(v, (bool, np.bool_))).to_numpy(bool)
    bad = is_bool | (values.isna().to_numpy() & ~column.isna().to_numpy())
    if bad.any():
        row = int(np.argmax(bad))
        what = "a boolean" if is_bool[row] else "not a number"
        raise DatasetError(
            f"{source}: row {row + 1}, column {name!r}: {_plain(column.iloc[row])!r} is {what}; expected a number"
        )
    return values.astype(float)


def _check_increasing(out: pd.DataFrame, source: str) -> None:
    """``step`` and ``time`` must strictly increase within each task in the order the rows are given.

    The rows are first grouped by (participant, task) with a stable sort, so rows of different tasks may
    interleave in the file; the error names the row as given (1-based) and the row it is compared with.
    """
    order = np.lexsort((out["task"].to_numpy(), out["participant"].to_numpy()))  # stable: file order kept
    grouped = out.iloc[order]
    group = (grouped["participant"] + "\x00" + grouped["task"]).to_numpy()
    same = group[1:] == group[:-1]
    for column in ("step", "time"):
        values = grouped[column].to_numpy()
        bad = same & (np.diff(values) <= 0)
        if bad.any():
            i = int(np.argmax(bad)) + 1
            row, previous = int(order[i]) + 1, int(order[i - 1]) + 1
            raise DatasetError(
                f"{source}: row {row}, column {column!r}: {values[i].item()!r} does not increase (previous "
                f"row of the task, row {previous}, has {values[i - 1].item()!r}) within participant "
                f"{grouped['participant'].iloc[i]!r}, task {grouped['task'].iloc[i]!r}; "
                f"{column} must strictly increase within a task"
            )


def read_dataset(path) -> CalibrationDataset:
    """Read and validate a ``.parquet`` or ``.csv`` file in the exchange format."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: no such file; give a .parquet or .csv file in the exchange format")
    suffix = path.suffix.lower()
    guards.check_content(path, suffix)
    try:
        if suffix == ".parquet":
            import pyarrow.parquet as pq

            guards.check_column_names(pq.read_schema(path).names, str(path))  # else pyarrow's many-line error
            frame = pd.read_parquet(path)
        elif suffix == ".csv":
            # Names are text as written ("NA" is a participant, not a missing value); only
            # the numeric columns read pandas' usual missing-value markers as NaN.
            # pandas renames a repeated name (a second label_0 becomes label_0.1): check the header as written
            written = pd.read_csv(path, header=None, nrows=1, dtype=str, keep_default_na=False).iloc[0]
            guards.check_column_names(written.tolist(), str(path))
            header = pd.read_csv(path, nrows=0).columns
            missing_markers = {c: sorted(_CSV_MISSING) for c in header if c not in ("participant", "task")}
            frame = pd.read_csv(
                path, dtype={"participant": str, "task": str}, keep_default_na=False, na_values=missing_markers
            )
            for column in ("participant", "task"):
                if column in frame.columns:  # an empty name is still missing
                    frame[column] = frame[column].replace("", np.nan)
        else:
            raise DatasetError(f"{path}: unknown file type {suffix!r}; expected .parquet or .csv")
    except DatasetError:
        raise
    except Exception as exc:  # a corrupt or non-table file
        raise DatasetError(f"{path}: could not be read as {suffix[1:]}: {exc}") from exc
    return from_frame(frame, str(path))


def write_dataset(dataset, path) -> Path:
    """Write a dataset (or a frame that validates as one) to ``.parquet`` or ``.csv``.

    The file is written to a temporary name and moved into place, so an
    interrupted write never leaves a half-written dataset behind.
    """
    path = Path(path)
    if isinstance(dataset, pd.DataFrame):
        dataset = from_frame(dataset)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise DatasetError(f"{path}: unknown file type {suffix!r}; expected .parquet or .csv")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    if suffix == ".parquet":
        dataset.table.to_parquet(tmp, index=False)
    else:
        dataset.table.to_csv(tmp, index=False, float_format="%.17g")
    tmp.replace(path)
    return path
