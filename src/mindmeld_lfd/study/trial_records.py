"""The store's records of the test scene's drives: a drive's tick series with its labels
(:func:`rollout_ticks`), its trial (:func:`lfd_trial`), BC's collector that keeps each round's drive
(:class:`KeptDemonstrations`) and a policy saved beside the store with its SHA-256 (:func:`save_policy`).

Shared by the simulated study (:mod:`~mindmeld_lfd.study.mindmeld_study`) and a person's
(:mod:`~mindmeld_lfd.study.person_study`).
"""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from mindmeld_lfd.lfd import Demonstrations, Learner, Policy, Transitions, demonstration_transitions
from mindmeld_lfd.sim.rollout import CarTrajectory
from mindmeld_lfd.store import PolicyRecord, TickSeries, TrialRecord
from mindmeld_lfd.study.costs import section


def rollout_ticks(run: CarTrajectory, label=None, optimal=None, corrected=None) -> TickSeries:
    """The ``T`` acting states of a drive with the labels given there."""
    t = run.steps
    s = run.states[:t]
    return TickSeries(
        time=np.arange(t) * run.dt,
        x=s[:, 0],
        y=s[:, 1],
        heading=s[:, 2],
        speed=s[:, 3],
        wheel=s[:, 4],
        label=label,
        optimal=optimal,
        corrected=corrected,
    )


def lfd_trial(participant, kind, condition, iteration, scene, run: CarTrajectory, started, ticks) -> TrialRecord:
    """The store's record of one drive of the test scene (a demonstration, rollout or evaluation) and its outcome."""
    return TrialRecord(
        participant=participant,
        kind=kind,
        condition=condition,
        iteration=iteration,
        task=scene,
        goal_reached=bool(run.goal_reached),
        collided=bool(run.collided),
        final_distance=max(0.0, float(run.final_distance)),
        steps=int(run.steps),
        duration=float(run.time),
        started_at=started,
        ended_at=max(started, datetime.now(UTC)),
        ticks=ticks,
    )


class KeptDemonstrations(Demonstrations):
    """BC's collector, keeping each round's drive so its trial can be recorded with the actual wheel."""

    def collect(self, learner: Learner, run: CarTrajectory, iteration: int) -> Transitions:
        new, self.drive_ = demonstration_transitions(
            self.teacher, learner.scene, learner.config, learner.truth, iteration
        )
        return new


def save_policy(store, config, directory: Path, participant, condition, iteration, policy: Policy) -> None:
    """Save ``policy`` under ``directory/participant/condition-iteration`` and record its path and hash."""
    folder = directory / participant / f"{condition}-{iteration}"
    with section("store"):
        policy.save(folder)
        record = PolicyRecord.from_file(participant, condition, iteration, folder / "weights.pt")
        relative = (folder / "weights.pt").relative_to(directory.parent)
        store.record_policy(config.study, replace(record, path=str(relative)))
