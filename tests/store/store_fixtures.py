"""Deterministic records for the store tests, shared with the writer subprocess (``store_writer.py``)."""

from __future__ import annotations

import os
import sys
import zlib
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

import mindmeld_lfd
from mindmeld_lfd.store import ParticipantRecord, StudyRecord, TickSeries, TrialRecord

STUDY = "study-a"
START = datetime(2026, 3, 1, 9, 30, 0, 123456, tzinfo=UTC)
CONFIG = {"iterations": 12, "scene": "test_1", "participants": [76, 42], "learning_rate": 0.001}


def study_record(name: str = STUDY) -> StudyRecord:
    return StudyRecord(name, "mindmeld", CONFIG, seed=7)


def participant(name: str, group: str = "test") -> ParticipantRecord:
    order = ("dagger", "mindmeld", "bc") if group == "test" else ()
    return ParticipantRecord(name, group, order, {"gain": 0.1 + len(name) / 3, "delay_s": -0.07})


def ticks(seed: int, n: int = 60, *, labels: bool = True) -> TickSeries:
    """A tick series of awkward float64 values (not representable in fewer bits), NaN in the optimal labels."""
    rng = np.random.default_rng(seed)
    time = np.cumsum(rng.uniform(0.05, 0.15, n))
    optimal = np.clip(rng.normal(0.0, 300.0, n), -540.0, 540.0)  # wheel degrees, within the wheel range
    optimal[::7] = np.nan  # a person has no optimal label at some ticks
    return TickSeries(
        time=time,
        x=rng.normal(size=n) * np.pi,
        y=rng.normal(size=n) / 3.0,
        heading=rng.uniform(-np.pi, np.pi, n),
        speed=rng.uniform(0.0, 2.5, n),
        wheel=rng.uniform(-540.0, 540.0, n),
        label=rng.uniform(-540.0, 540.0, n) if labels else None,
        optimal=optimal if labels else None,
        corrected=rng.uniform(-540.0, 540.0, n) if labels else None,
    )


def trial(name: str, index: int, *, kind: str = "evaluation", condition: str = "dagger", n: int = 60) -> TrialRecord:
    """Trial ``index`` of participant ``name``: every value a function of (name, index)."""
    seed = zlib.crc32(f"{name}/{index}".encode())
    started = START + timedelta(seconds=37.25 * index)
    return TrialRecord(
        participant=name,
        kind=kind,
        condition=condition,
        iteration=index,
        task="test_1",
        goal_reached=index % 3 == 0,
        collided=index % 4 == 1,
        final_distance=index / 7 + 1 / 3,
        steps=n,
        duration=n * 0.1 + 1e-9 * index,
        started_at=started,
        ended_at=started + timedelta(seconds=n * 0.1),
        ticks=ticks(seed, n),
    )


def same_ticks(a: TickSeries, b: TickSeries) -> bool:
    """Equal bit for bit, NaN where NaN (None where None)."""
    for name in ("time", "x", "y", "heading", "speed", "wheel", "label", "optimal", "corrected"):
        left, right = getattr(a, name), getattr(b, name)
        if (left is None) != (right is None):
            return False
        if left is not None and not (left.dtype == right.dtype and np.array_equal(left, right, equal_nan=True)):
            return False
    return True


def subprocess_env() -> dict[str, str]:
    """The environment of a writer subprocess: it imports the same mindmeld_lfd as the tests."""
    source = str(Path(mindmeld_lfd.__file__).resolve().parents[1])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([source, env.get("PYTHONPATH", "")])
    return env


WRITER = [sys.executable, str(Path(__file__).with_name("store_writer.py"))]
