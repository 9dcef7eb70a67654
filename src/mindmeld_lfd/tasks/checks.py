"""Plausibility checks of a calibration dataset's units and signs: warnings, not errors.

:func:`~mindmeld_lfd.tasks.dataset.from_frame` refuses what cannot be read; these checks flag what reads fine
but is probably in the wrong unit or sign for the steering convention (DESIGN.md: wheel degrees in
[-540, 540], positive = left; time in seconds). Real data can be odd, so the commands that read a lab's data
(train, embed, correct, evaluate, coach, style measure) print each message on stderr and go on.
"""

from __future__ import annotations

import numpy as np

from mindmeld_lfd.sim.car import WHEEL_LIMIT_DEG, CarConfig
from mindmeld_lfd.tasks.dataset import CalibrationDataset

SCALE_RATIO = 10.0
"""Spreads of ``label_i`` and ``truth_i`` further apart than this read as two units (radians vs degrees: 57.3)."""
NEGATIVE_CORRELATION = -0.3
"""A participant whose labels correlate with the truth below this reads as sign-flipped."""
TIME_STEP_RANGE = (1e-3, 10.0)
"""Median seconds per step outside this reads as milliseconds or sample indices (the simulator steps 0.1 s)."""
_NOT_STEERING = "if this column is not steering in wheel degrees, ignore this warning (nothing was changed)"


def _names(names: list[str], limit: int = 5) -> str:
    return ", ".join(names[:limit]) + (f" and {len(names) - limit} more" if len(names) > limit else "")


def unit_warnings(dataset: CalibrationDataset) -> list[str]:
    """One message per suspicious column of ``dataset`` (each names the file and the column and says what is
    expected): label or truth values beyond the wheel's lock, labels and truth on scales more than
    :data:`SCALE_RATIO` apart, labels negatively correlated with the truth (a sign flip), and a median time step
    outside :data:`TIME_STEP_RANGE` or a time equal to the step index. Empty when nothing looks wrong."""
    table, source = dataset.table, dataset.source
    warnings = []
    for column in [*dataset.label_columns, *dataset.truth_columns]:
        warnings += _lock_warning(table, column, source)
    for label, truth in zip(dataset.label_columns, dataset.truth_columns):
        known = np.isfinite(table[truth].to_numpy(float))
        if known.sum() < 3:
            continue
        rows = table[known]
        warnings += _scale_warning(rows, label, truth, source)
        warnings += _sign_warning(rows, label, truth, source)
    warnings += _time_warning(table, source)
    return warnings


def _lock_warning(table, column: str, source: str) -> list[str]:
    values = table[column].to_numpy(float)
    beyond = np.abs(values) > WHEEL_LIMIT_DEG
    if not beyond.any():
        return []
    row = table.iloc[int(np.nanargmax(np.where(beyond, np.abs(values), -np.inf)))]
    return [
        f"{source}: column {column!r}: {int(beyond.sum())} value(s) beyond the steering wheel's lock of "
        f"±{WHEEL_LIMIT_DEG:g} degrees (largest {row[column]:.6g}, participant {row.participant!r}, task "
        f"{row.task!r}, step {row.step}); the steering convention is wheel degrees in [-{WHEEL_LIMIT_DEG:g}, "
        f"{WHEEL_LIMIT_DEG:g}], positive = left; {_NOT_STEERING}"
    ]


def _scale_warning(rows, label: str, truth: str, source: str) -> list[str]:
    spread_label, spread_truth = float(rows[label].std()), float(rows[truth].std())
    if not (spread_label > 0 and spread_truth > 0):
        return []
    ratio = max(spread_label, spread_truth) / min(spread_label, spread_truth)
    if ratio <= SCALE_RATIO:
        return []
    smaller = label if spread_label < spread_truth else truth
    return [
        f"{source}: columns {label!r} and {truth!r} are on scales {ratio:.3g}x apart (standard deviation "
        f"{spread_label:.4g} vs {spread_truth:.4g}); both should be wheel degrees (radians read 57.3x smaller): "
        f"convert {smaller!r} to the other's unit; {_NOT_STEERING}"
    ]


def _sign_warning(rows, label: str, truth: str, source: str) -> list[str]:
    flipped, correlations = [], {}
    for participant, person in rows.groupby("participant", sort=True):
        a, o = person[label].to_numpy(float), person[truth].to_numpy(float)
        if len(a) < 3 or a.std() == 0 or o.std() == 0:
            continue
        correlations[participant] = r = float(np.corrcoef(a, o)[0, 1])
        if r < NEGATIVE_CORRELATION:
            flipped.append(str(participant))
    if not flipped:
        return []
    values = [correlations[p] for p in flipped]
    return [
        f"{source}: column {label!r} is negatively correlated with {truth!r} for {len(flipped)} of "
        f"{len(correlations)} participant(s) (r from {min(values):.2f} to {max(values):.2f}: {_names(flipped)}): "
        f"is its sign flipped? The steering convention is positive = left (counter-clockwise); negate the "
        f"labels of a wheel that reads positive = right"
    ]


def _time_warning(table, source: str) -> list[str]:
    group = table["participant"] + "\x00" + table["task"]
    same = (group.to_numpy()[1:] == group.to_numpy()[:-1]) if len(table) > 1 else np.zeros(0, bool)
    steps = np.diff(table["time"].to_numpy(float))[same]
    if not len(steps):
        return []
    dt, low, high = float(np.median(steps)), *TIME_STEP_RANGE
    simulator = CarConfig().dt
    if np.array_equal(table["time"].to_numpy(float), table["step"].to_numpy(float)):
        return [
            f"{source}: column 'time' equals column 'step' in every row: sample indices rather than seconds? "
            f"time is in seconds (the simulator steps {simulator:g} s)"
        ]
    if low <= dt <= high:
        return []
    advice = (
        "milliseconds read 1000x larger: divide them by 1000"
        if dt > high
        else "a time in kiloseconds or hours reads smaller: convert it to seconds"
    )
    return [
        f"{source}: column 'time': the median time step is {dt:.4g} s, but time is in seconds (the simulator "
        f"steps {simulator:g} s); {advice}"
    ]


def training_notes(dataset: CalibrationDataset, half_width: int | None = None) -> list[str]:
    """Notes on data that trains but less well than it looks: participants with a single task (none of it can
    be held out for early stopping, and evaluating a new person takes 2 tasks) and a window half-width whose
    window (``2 * half_width + 1`` steps) is longer than every task."""
    notes = []
    single = [p for p in dataset.participants if len(dataset.tasks(p)) == 1]
    if single and len(single) < len(dataset.participants):
        notes.append(
            f"{dataset.source}: participant(s) {_names(single)} have a single task, so none of theirs is held "
            f"out to watch for overfitting (the others' are); give them 2 or more tasks for that"
        )
    if half_width is not None:
        longest = int(dataset.table.groupby(["participant", "task"]).size().max())
        if 2 * half_width + 1 > longest:
            notes.append(
                f"{dataset.source}: --half-width {half_width} makes a window of {2 * half_width + 1} steps, longer "
                f"than every task (the longest has {longest} steps): every window is mostly padding; a half-width "
                f"of at most {(longest - 1) // 2} fits in it"
            )
    return notes
