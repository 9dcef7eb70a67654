"""Tick series in wheel degrees stay in the wheel's range, and a trial's steps are its ticks (RecordError naming
the field, the first bad tick and what is right)."""

import dataclasses

import numpy as np
import pytest
from store_fixtures import trial

from mindmeld_lfd.errors import RecordError
from mindmeld_lfd.store import TickSeries


def _ticks(n: int = 3, **columns) -> TickSeries:
    zeros = {name: np.zeros(n) for name in ("x", "y", "heading", "speed", "wheel")}
    return TickSeries(time=np.arange(n) * 0.1, **{**zeros, **columns})


@pytest.mark.parametrize(
    "column, values, message",
    [
        ("wheel", [1000.0, -9000.0], "TickSeries.wheel must be wheel degrees in [-540, 540] at every tick, got '1000.0 at tick 0'"),
        ("wheel", [0.0, -540.5], "TickSeries.wheel must be wheel degrees in [-540, 540] at every tick, got '-540.5 at tick 1'"),
        ("label", [5000.0, 0.0], "TickSeries.label must be wheel degrees in [-540, 540] at every tick, got '5000.0 at tick 0'"),
        ("optimal", [np.nan, 541.0], "TickSeries.optimal must be wheel degrees in [-540, 540] at every tick, got '541.0 at tick 1'"),
        ("corrected", [0.0, 1e6], "TickSeries.corrected must be wheel degrees in [-540, 540] at every tick, got '1000000.0 at tick 1'"),
    ],
)  # fmt: skip
def test_wheel_and_labels_outside_the_wheel_range_are_refused_when_recorded(column, values, message):
    ticks = _ticks(2, **{column: values})  # a series read back from a store is not refused
    with pytest.raises(RecordError) as caught:
        dataclasses.replace(trial("p01", 0, n=2), ticks=ticks)
    assert str(caught.value) == message


def test_the_wheel_range_itself_and_missing_labels_are_kept():
    ticks = _ticks(3, wheel=[-540.0, 0.0, 540.0], label=[540.0, np.nan, -540.0], optimal=[np.nan] * 3)
    assert ticks.wheel.tolist() == [-540.0, 0.0, 540.0] and ticks.label[[0, 2]].tolist() == [540.0, -540.0]
    assert np.isnan(ticks.optimal).all() and ticks.corrected is None
    assert dataclasses.replace(trial("p01", 0, n=3), ticks=ticks).ticks is ticks


def test_a_trial_with_ticks_has_as_many_steps_as_ticks():
    good = trial("p01", 2, n=5)
    assert good.steps == 5 == len(good.ticks)
    with pytest.raises(RecordError) as caught:
        dataclasses.replace(good, steps=99)
    assert str(caught.value) == "TrialRecord.steps must be the number of ticks in TrialRecord.ticks (5), got 99"
    assert dataclasses.replace(good, steps=99, ticks=None).steps == 99  # without ticks, steps is all there is
