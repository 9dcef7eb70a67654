"""The MIND MELD calibration protocol: a teacher labels the 16 recorded calibration rollouts, one tick at a time.

MIND MELD (Sec. V-E) has every participant watch 4 practice and 12 calibration tasks, robot
rollouts recorded in advance, and correct them with the steering wheel; the person's wheel
angle at each tick is their label ``a_t`` and the oracle's ``o_t`` is known there. This module
is that protocol, written once against :class:`~mindmeld_lfd.teachers.interface.Teacher`: a
synthetic teacher in a simulation and a person behind the web app's socket
(:mod:`mindmeld_lfd.web.session`) run through exactly this code.

Each task is an :class:`~mindmeld_lfd.teachers.interface.Episode` (``mode="replay"``) of the
recorded rollout, one :class:`~mindmeld_lfd.teachers.interface.Observation` per tick. When a task
ends its trial (kind ``calibration``, condition ``none``, the task's name, the ticks with the
robot's state, the teacher's label and the optimal label) is committed to the study store in one
transaction. A participant cut off mid-session resumes at the first task without a trial: the task
in progress when it was cut off is shown again from its start, and nothing is recorded twice.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from mindmeld_lfd.errors import ConfigError, StoreError
from mindmeld_lfd.store import ParticipantRecord, StudyRecord, StudyStore, TickSeries, TrialRecord
from mindmeld_lfd.tasks.calibration import CalibrationTask, CalibrationTaskSet
from mindmeld_lfd.teachers.interface import Episode, Observation, Teacher

PROTOCOL = "mindmeld-calibration"
"""The protocol's name (``mindmeld-lfd bot --protocol``, the study config's ``protocol``)."""
DEFAULT_STUDY = "mindmeld-calibration"
WHEEL_LIMIT = 540.0
"""A label is a wheel angle in degrees within ``[-540, 540]`` (DESIGN.md units)."""


@dataclass(frozen=True)
class CalibrationProgress:
    """Where a participant stands in the protocol."""

    participant: str
    status: str
    """``pending``, ``in_progress`` or ``complete`` (the store's participant status)."""
    done: tuple[str, ...]
    """Tasks with a recorded trial, in task order."""
    remaining: tuple[str, ...]
    """Tasks still to label, in task order; the first is where the participant resumes."""

    @property
    def total(self) -> int:
        return len(self.done) + len(self.remaining)


def study_record(task_set: CalibrationTaskSet, study: str = DEFAULT_STUDY, seed: int = 0) -> StudyRecord:
    """The store's record of a calibration study over ``task_set`` (its config names the protocol and the tasks)."""
    config = {
        "protocol": PROTOCOL,
        "task_seed": task_set.config.seed,
        "tasks": [t.name for t in task_set.tasks],
        "practice_tasks": [t.name for t in task_set.practice_tasks],
        "steps": [t.rollout.length for t in task_set.tasks],
    }
    return StudyRecord(study, "mindmeld", config, seed)


def ensure_study(store: StudyStore, task_set: CalibrationTaskSet, study: str = DEFAULT_STUDY, seed: int = 0) -> None:
    """Add the calibration study to ``store`` (a no-op when it is already there with the same tasks and seed)."""
    store.add_study(study_record(task_set, study, seed))


def add_participants(store: StudyStore, study: str, participants: list[str], styles: list | None = None) -> int:
    """Add calibration-group participants by pseudonym (``styles``: a synthetic person's true style, or None)."""
    styles = styles if styles is not None else [None] * len(participants)
    return store.add_participants(
        study, [ParticipantRecord(p, "calibration", (), s) for p, s in zip(participants, styles, strict=True)]
    )


def episode(task: CalibrationTask, seed: int = 0) -> Episode:
    """The replayed episode of one calibration task."""
    rollout = task.rollout
    return Episode(
        name=task.name, scene=task.scene, dt=float(rollout.dt), mode="replay", steps=rollout.length, seed=seed
    )


def observations(task: CalibrationTask) -> Iterator[Observation]:
    """What the teacher is shown at each tick of a task's recorded rollout, in step order."""
    r = task.rollout
    for t in range(r.length):
        yield Observation(
            step=t,
            time=float(r.time[t]),
            pose=(float(r.pose[t, 0]), float(r.pose[t, 1]), float(r.pose[t, 2])),
            speed=float(r.speed[t]),
            wheel=float(r.wheel[t]),
            wheel_command=float(r.command[t]),
        )


def label_task(teacher: Teacher, task: CalibrationTask, seed: int = 0, participant: str | None = None) -> np.ndarray:
    """The teacher's label ``a_t`` at every tick of a task (raises ConfigError for a label out of range, naming
    ``participant`` when given)."""
    who = "" if participant is None else f"participant {participant}, "
    teacher.begin_episode(episode(task, seed))
    labels = np.empty(task.rollout.length)
    for obs in observations(task):
        value = teacher.act(obs)
        if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
            raise ConfigError(f"{who}{task.name} tick {obs.step}: the teacher's label must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value) or abs(value) > WHEEL_LIMIT:
            raise ConfigError(
                f"{who}{task.name} tick {obs.step}: the teacher's label must be a finite wheel angle in "
                f"[-{WHEEL_LIMIT:g}, {WHEEL_LIMIT:g}] degrees, got {value!r}"
            )
        labels[obs.step] = value
    teacher.end_episode()
    return labels


def trial_record(
    participant: str, task: CalibrationTask, labels: np.ndarray, started_at: datetime, ended_at: datetime
) -> TrialRecord:
    """The calibration trial of one labelled task: the rollout's outcome and every tick with both labels."""
    r = task.rollout
    final_distance = float(task.scene.distance_to_goal(r.final_pose[None, :])[0])
    ticks = TickSeries(
        time=r.time,
        x=r.pose[:, 0],
        y=r.pose[:, 1],
        heading=r.pose[:, 2],
        speed=r.speed,
        wheel=r.wheel,
        label=labels,
        optimal=r.optimal_label,
    )
    return TrialRecord(
        participant=participant,
        kind="calibration",
        condition="none",
        iteration=0,
        task=task.name,
        goal_reached=task.outcome == "goal",
        collided=task.outcome == "collision",
        final_distance=final_distance,
        steps=r.length,
        duration=r.duration,
        started_at=started_at,
        ended_at=ended_at,
        ticks=ticks,
    )


def progress(store: StudyStore, study: str, participant: str, task_set: CalibrationTaskSet) -> CalibrationProgress:
    """Which tasks a participant has done and which remain (read from the store)."""
    _, status = store.participant(study, participant)
    trials = store.trials(study, participant=participant, kind="calibration")
    recorded = set(trials["task"])
    done = tuple(t.name for t in task_set.tasks if t.name in recorded)
    remaining = tuple(t.name for t in task_set.tasks if t.name not in recorded)
    return CalibrationProgress(participant, status, done, remaining)


def run_calibration(
    store: StudyStore,
    study: str,
    participant: str,
    teacher: Teacher,
    task_set: CalibrationTaskSet,
    seed: int = 0,
    on_trial: Callable[[str, int], None] | None = None,
) -> CalibrationProgress:
    """Run (or resume) the calibration protocol for one participant; return their progress at the end.

    A pending participant is begun; one in progress resumes at its first task without a trial; a
    complete one is left alone. Each task's trial is committed when the task ends (``on_trial(task,
    trial_id)`` is called after each commit). An exception from the teacher (a person's connection
    lost) ends the run with the task in progress unrecorded; the next run shows it again.
    """
    now = progress(store, study, participant, task_set)
    if now.status == "complete":
        return now
    if now.status == "pending":
        store.begin_participant(study, participant)
    else:  # resumed: a server upgraded in between says so in the participant's events
        store.note_software(study, participant)
    for name in now.remaining:
        task = task_set.task(name)
        started = datetime.now(UTC)
        labels = label_task(teacher, task, seed, participant)
        try:
            trial_id = store.record_trial(study, trial_record(participant, task, labels, started, datetime.now(UTC)))
        except StoreError:
            # Recorded meanwhile by another run of the same participant (a second browser tab): not twice.
            if name in progress(store, study, participant, task_set).done:
                continue
            raise
        if on_trial is not None:
            on_trial(name, trial_id)
    store.mark_complete(study, participant)
    return progress(store, study, participant, task_set)
