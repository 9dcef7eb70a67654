"""The records a study writes into the store: plain frozen dataclasses that check their own fields.

A record is checked when it is made, so a bad value (a NaN distance, an unknown
condition, a negative iteration) raises :class:`~mindmeld_lfd.errors.RecordError`
naming the record, the field, the value and what would be right, before anything
reaches the database. Times are timezone-aware datetimes; the store keeps them in UTC.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import RecordError
from mindmeld_lfd.provenance import file_sha256
from mindmeld_lfd.sim.car import WHEEL_LIMIT_DEG, first_outside_wheel_range

STUDY_KINDS = ("mindmeld", "reciprocal")
"""A MIND MELD LfD study, or a Reciprocal MIND MELD coaching study."""
GROUPS = ("calibration", "test")
"""Calibration participants train MIND MELD; test participants teach the robot (MIND MELD Sec. V-E)."""
PARTICIPANT_STATUSES = ("pending", "in_progress", "complete")
TRIAL_KINDS = ("calibration", "demonstration", "rollout", "evaluation")
"""A calibration task labelled, a demonstration driven by the teacher, a policy's rollout labelled by the
teacher, an evaluation of a policy on the test scene (no teacher)."""
CONDITIONS = ("none", "bc", "dagger", "mindmeld", "oracle", "cooperative", "adversarial", "no_feedback")
"""``none`` for trials outside a condition (calibration tasks, the initial demonstration); the LfD agents of
MIND MELD Sec. V-C plus the oracle upper bound; the feedback conditions of Reciprocal MIND MELD."""
MAX_NAME_LENGTH = 128


def _fail(record: object, field: str, value: object, right: str) -> RecordError:
    return RecordError(f"{type(record).__name__}.{field} must be {right}, got {value!r}")


def _check_name(record: object, field: str) -> None:
    value = getattr(record, field)
    if not isinstance(value, str) or not value.strip() or len(value) > MAX_NAME_LENGTH:
        raise _fail(record, field, value, f"a non-empty string of at most {MAX_NAME_LENGTH} characters")


def _check_choice(record: object, field: str, choices: Sequence[str]) -> None:
    value = getattr(record, field)
    if value not in choices:
        raise _fail(record, field, value, "one of " + ", ".join(repr(c) for c in choices))


def _check_count(record: object, field: str) -> None:
    value = getattr(record, field)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise _fail(record, field, value, "an integer >= 0")
    object.__setattr__(record, field, int(value))


def _check_non_negative(record: object, field: str, unit: str) -> None:
    value = getattr(record, field)
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
        raise _fail(record, field, value, f"a finite number >= 0 ({unit})")
    object.__setattr__(record, field, float(value))


def _check_flag(record: object, field: str) -> None:
    value = getattr(record, field)
    if not isinstance(value, bool | np.bool_):
        raise _fail(record, field, value, "True or False")
    object.__setattr__(record, field, bool(value))


def _check_time(record: object, field: str) -> None:
    value = getattr(record, field)
    if not isinstance(value, datetime) or value.tzinfo is None or value.utcoffset() is None:
        raise _fail(record, field, value, "a timezone-aware datetime, e.g. datetime.now(timezone.utc)")


def _check_json(record: object, field: str, *, optional: bool = False) -> None:
    value = getattr(record, field)
    if value is None and optional:
        return
    try:
        # A round trip through JSON: what is stored is exactly what comes back.
        object.__setattr__(record, field, json.loads(json.dumps(value, allow_nan=False)))
    except (TypeError, ValueError) as error:
        raise _fail(record, field, value, f"plain JSON data without NaN or infinity ({error})") from None


@dataclasses.dataclass(frozen=True)
class StudyRecord:
    """One study: its name (unique in the store), kind, the full config that produced it, seed and code version."""

    name: str
    kind: str
    config: Mapping
    seed: int
    code_version: str = ""
    """The mindmeld-lfd version that ran the study (the installed one when left empty)."""
    created_at: datetime | None = None
    """Set by the store when the study is added."""

    def __post_init__(self) -> None:
        _check_name(self, "name")
        _check_choice(self, "kind", STUDY_KINDS)
        _check_json(self, "config")
        if not isinstance(self.config, dict):
            raise _fail(self, "config", self.config, "a mapping of option names to values")
        _check_count(self, "seed")
        if not isinstance(self.code_version, str):
            raise _fail(self, "code_version", self.code_version, "a version string")
        if self.created_at is not None:
            _check_time(self, "created_at")


@dataclasses.dataclass(frozen=True)
class ParticipantRecord:
    """A pseudonymous participant: group, the order of their conditions and, when synthetic, their true style."""

    participant: str
    group: str
    condition_order: tuple[str, ...] = ()
    true_style: Mapping | None = None
    """The synthetic teacher's ground-truth style parameters (None for a person)."""
    synthetic: bool = False
    """A synthetic teacher (a simulated participant, or a bot taking part in a study app's study), not a person."""

    def __post_init__(self) -> None:
        _check_name(self, "participant")
        _check_choice(self, "group", GROUPS)
        _check_flag(self, "synthetic")
        order = tuple(self.condition_order)
        object.__setattr__(self, "condition_order", order)
        bad = [c for c in order if c not in CONDITIONS or c == "none"]
        if bad or len(set(order)) != len(order):
            raise _fail(self, "condition_order", order, "distinct conditions from " + ", ".join(CONDITIONS[1:]))
        _check_json(self, "true_style", optional=True)


TICK_COLUMNS = ("time", "x", "y", "heading", "speed", "wheel", "label", "optimal", "corrected")
"""Per-tick columns: time s, rear-axle pose (m, m, rad), speed m/s, actual wheel deg, and the labels in deg:
the teacher's ``a_t``, the optimal ``o_t`` and the corrected ``a_t + d̂_t`` (the last three optional)."""
REQUIRED_TICK_COLUMNS = TICK_COLUMNS[:6]
WHEEL_TICK_COLUMNS = TICK_COLUMNS[5:]
"""The columns in wheel degrees, each within [-540, 540] (DESIGN.md units): the wheel and the three labels."""


@dataclasses.dataclass(frozen=True, eq=False)
class TickSeries:
    """The car's state and the labels at every control tick of one trial, as float64 arrays of one length.

    The kinematic columns must be finite; a label column may be absent (None) or hold NaN where no label
    was given (a person has no optimal label). The wheel and the labels are wheel degrees within [-540, 540]:
    :class:`TrialRecord` checks that when a trial is recorded (:func:`check_wheel_ranges`), not when stored ticks
    are read back, so nothing once stored becomes unreadable.
    """

    time: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    wheel: np.ndarray
    label: np.ndarray | None = None
    optimal: np.ndarray | None = None
    corrected: np.ndarray | None = None

    def __post_init__(self) -> None:
        length = None
        for name in TICK_COLUMNS:
            value = getattr(self, name)
            if value is None and name not in REQUIRED_TICK_COLUMNS:
                continue
            try:
                array = np.array(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise _fail(self, name, value, "a 1-D array of numbers") from None
            if array.ndim != 1:
                raise _fail(self, name, f"array of shape {array.shape}", "a 1-D array")
            if length is None:
                length = array.size
            elif array.size != length:
                raise _fail(self, name, f"{array.size} values", f"{length} values like TickSeries.time")
            if name in REQUIRED_TICK_COLUMNS and not np.isfinite(array).all():
                first = int(np.flatnonzero(~np.isfinite(array))[0])
                raise _fail(self, name, f"{array[first]} at tick {first}", "finite at every tick")
            if np.isinf(array).any():
                first = int(np.flatnonzero(np.isinf(array))[0])
                raise _fail(
                    self, name, f"{array[first]} at tick {first}", "a finite label, or NaN where none was given"
                )
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        if np.any(np.diff(self.time) < 0):
            first = int(np.flatnonzero(np.diff(self.time) < 0)[0]) + 1
            raise _fail(self, "time", f"{self.time[first]} s at tick {first}", "non-decreasing")

    def __len__(self) -> int:
        return int(self.time.size)

    def columns(self) -> dict[str, np.ndarray]:
        """The columns present, by name, in the order of :data:`TICK_COLUMNS`."""
        return {name: getattr(self, name) for name in TICK_COLUMNS if getattr(self, name) is not None}


@dataclasses.dataclass(frozen=True)
class TrialRecord:
    """One trial of one participant, with its outcome and (optionally) its tick series.

    A trial is identified by (participant, kind, condition, iteration, task): recording the same key twice
    is refused, so a resumed runner cannot duplicate a trial. With ``ticks``, ``steps`` is their number
    (one tick per control step).
    """

    participant: str
    kind: str
    condition: str
    iteration: int
    task: str
    goal_reached: bool
    collided: bool
    final_distance: float
    """Distance from the car to the goal when the trial ended (m)."""
    steps: int
    duration: float
    """Simulated (or wall, for a person) duration of the trial (s)."""
    started_at: datetime
    ended_at: datetime
    ticks: TickSeries | None = None

    def __post_init__(self) -> None:
        _check_name(self, "participant")
        _check_choice(self, "kind", TRIAL_KINDS)
        _check_choice(self, "condition", CONDITIONS)
        _check_count(self, "iteration")
        _check_name(self, "task")
        _check_flag(self, "goal_reached")
        _check_flag(self, "collided")
        _check_non_negative(self, "final_distance", "m")
        _check_count(self, "steps")
        _check_non_negative(self, "duration", "s")
        _check_time(self, "started_at")
        _check_time(self, "ended_at")
        if self.ended_at < self.started_at:
            raise _fail(self, "ended_at", self.ended_at, f"not before started_at ({self.started_at})")
        if self.ticks is not None and not isinstance(self.ticks, TickSeries):
            raise _fail(self, "ticks", type(self.ticks).__name__, "a TickSeries or None")
        if self.ticks is not None and len(self.ticks) != self.steps:
            raise _fail(self, "steps", self.steps, f"the number of ticks in TrialRecord.ticks ({len(self.ticks)})")
        if self.ticks is not None:
            check_wheel_ranges(self.ticks)


def check_wheel_ranges(ticks: TickSeries) -> None:
    """Refuse a tick series whose wheel or labels leave [-540, 540] wheel degrees (DESIGN.md units), naming the
    column and the first such tick; NaN labels (none given) pass."""
    for name in WHEEL_TICK_COLUMNS:
        array = getattr(ticks, name)
        first = None if array is None else first_outside_wheel_range(array, missing_ok=True)
        if first is not None:
            raise _fail(
                ticks,
                name,
                f"{array[first]} at tick {first}",
                f"wheel degrees in [-{WHEEL_LIMIT_DEG:g}, {WHEEL_LIMIT_DEG:g}] at every tick",
            )


@dataclasses.dataclass(frozen=True)
class EmbeddingRecord:
    """A participant's personalized embedding ``w^(p)`` (MIND MELD Eq. 3), inferred from ``source``."""

    participant: str
    source: str
    """What it was inferred from, e.g. ``calibration`` or ``round 2``."""
    vector: tuple[float, ...]

    def __post_init__(self) -> None:
        _check_name(self, "participant")
        _check_name(self, "source")
        try:
            array = np.asarray(self.vector, dtype=np.float64)
        except (TypeError, ValueError):
            raise _fail(self, "vector", self.vector, "a 1-D sequence of numbers") from None
        if array.ndim != 1:
            raise _fail(self, "vector", f"array of shape {array.shape}", "a 1-D sequence of numbers")
        vector = tuple(float(v) for v in array)
        if not vector or not all(math.isfinite(v) for v in vector):
            raise _fail(self, "vector", self.vector, "a non-empty sequence of finite numbers")
        object.__setattr__(self, "vector", vector)


@dataclasses.dataclass(frozen=True)
class PolicyRecord:
    """A trained policy ``π_n``: the file its weights were saved to and the SHA-256 of that file."""

    participant: str
    condition: str
    iteration: int
    path: str
    sha256: str

    def __post_init__(self) -> None:
        _check_name(self, "participant")
        _check_choice(self, "condition", CONDITIONS)
        _check_count(self, "iteration")
        object.__setattr__(self, "path", str(self.path))
        if not self.path:
            raise _fail(self, "path", self.path, "the path of the saved weights file")
        digest = self.sha256
        if not isinstance(digest, str) or len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            raise _fail(self, "sha256", digest, "64 lowercase hexadecimal digits (hashlib.sha256(...).hexdigest())")

    @classmethod
    def from_file(cls, participant: str, condition: str, iteration: int, path: str | Path) -> PolicyRecord:
        """The record of a weights file already saved at ``path``, its hash computed from the file."""
        return cls(participant, condition, iteration, str(path), file_sha256(path))


@dataclasses.dataclass(frozen=True)
class EventRecord:
    """Something that happened to a participant at a time (a feedback shown, a pause, a device change)."""

    participant: str
    kind: str
    time: datetime
    payload: Mapping = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_name(self, "participant")
        _check_name(self, "kind")
        _check_time(self, "time")
        _check_json(self, "payload")


@dataclasses.dataclass(frozen=True)
class SurveyResponse:
    """One answer of a participant to one item of a questionnaire (e.g. a Likert item of a trust scale)."""

    participant: str
    instrument: str
    item: str
    response: str | float | int
    """A number (a scale point) or free text."""

    def __post_init__(self) -> None:
        _check_name(self, "participant")
        _check_name(self, "instrument")
        _check_name(self, "item")
        value = self.response
        if isinstance(value, bool) or not isinstance(value, str | numbers.Real):
            raise _fail(self, "response", value, "a number or a string")
        if isinstance(value, numbers.Real) and not math.isfinite(value):
            raise _fail(self, "response", value, "a finite number or a string")

    @property
    def value(self) -> float | None:
        """The response as a number, or None for free text."""
        return None if isinstance(self.response, str) else float(self.response)
