"""The MIND MELD study protocol (MIND MELD Alg. 1, Sec. V-C..V-E), written once against the teacher interface.

1. **Calibration group**: each person labels the calibration tasks (:mod:`~mindmeld_lfd.study.calibration`);
   MIND MELD is trained on their labels of the non-practice tasks, read back from the store
   (:func:`~mindmeld_lfd.study.study_setup.fit_mindmeld`).
2. **Test group**, one person at a time (:func:`run_test_participant`): the calibration tasks (-> the
   embedding ``w^(p)``, Alg. 1 lines 5-7), one initial demonstration of the test scene (-> ``pi_0``, shared
   by the person's three conditions), then BC, DAgger and MIND MELD-DAgger in the person's counterbalanced
   order, ``N`` iterations each; then (unless ``StudyConfig.oracle_dagger`` is off) oracle-DAgger (condition
   ``oracle``, an upper bound, not a condition of the study), started from the oracle's own drive of the scene.

Every trial is committed to the store when it ends: the calibration tasks (kind ``calibration``), the
demonstrations (kind ``demonstration``: condition ``none`` for the initial one, ``bc`` for BC's rounds,
``oracle`` for the oracle's drive), the labelled robot rollouts of the corrective conditions (kind
``rollout``: the teacher's ``a_t``, the optimal ``o_t`` and, for MIND MELD, the corrected ``a_t + d_hat_t``
per tick) and at each iteration ``n`` the evaluation of ``pi_{n-1}`` (kind ``evaluation``: what the person
watches). ``pi_0`` and each condition's final policy are saved beside the store with their SHA-256.
A test participant cut off mid-run is redone from the start (its data deleted first); a calibration
participant resumes at its first unlabelled task.

Its settings are :mod:`~mindmeld_lfd.study.study_config`'s, the setup before the test group
:mod:`~mindmeld_lfd.study.study_setup`'s, and the trials and policies are written by
:mod:`~mindmeld_lfd.study.trial_records`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.lfd import (
    Learner,
    LearnerConfig,
    Transitions,
    copy_policy,
    dagger,
    demonstration_transitions,
    mindmeld_dagger,
    oracle_dagger,
)
from mindmeld_lfd.sim.rollout import CarTrajectory
from mindmeld_lfd.store import EmbeddingRecord, StudyStore, TrialRecord
from mindmeld_lfd.study import calibration
from mindmeld_lfd.study.calibration_data import calibration_dataset, corrected_labels
from mindmeld_lfd.study.costs import MeteredPolicy, metering, record_cost, section
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.study.teachers import make_teacher, participant_name
from mindmeld_lfd.study.trial_records import KeptDemonstrations, lfd_trial, rollout_ticks, save_policy
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet
from mindmeld_lfd.teachers import Truth


def truth_for(task_set: CalibrationTaskSet, oracle) -> Truth:
    """The privileged channel of a synthetic participant: the calibration tasks' optimal labels and the oracle."""
    return Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks}, oracle=oracle)


@dataclass
class StudyContext:
    """What every participant's run shares: the store, the config, the tasks, the scene, its oracle, the model,
    and the study folder (policies are saved under ``DIR/policies``)."""

    store: StudyStore
    config: StudyConfig
    task_set: CalibrationTaskSet
    scene: object
    oracle: object
    model: object | None
    directory: Path
    shared: dict = field(default_factory=dict)
    """What one process computes once for all its participants (the oracle's own drive of the scene)."""

    def teacher(self, group: str, index: int):
        name = participant_name(group, index)
        return make_teacher(
            self.config.teacher_factory,
            group,
            self.config.group_size(group),
            self.config.seed,
            index,
            name,
            truth_for(self.task_set, self.oracle),
        )


# ---------------------------------------------------------------- one participant
def run_calibration_participant(ctx: StudyContext, index: int) -> str:
    """Calibration participant ``index`` labels the calibration tasks (resuming where it was cut off)."""
    name = participant_name("calibration", index)
    _, status = ctx.store.participant(ctx.config.study, name)
    if status != "complete":
        with metering() as meter:
            teacher = ctx.teacher("calibration", index)
            with section("calibration"):
                calibration.run_calibration(
                    ctx.store, ctx.config.study, name, teacher, ctx.task_set, seed=ctx.config.seed
                )
            record_cost(ctx.store, ctx.config.study, name, meter, "calibration")
    return name


def run_test_participant(ctx: StudyContext, index: int) -> str:
    """Test participant ``index``: calibration tasks, embedding, initial demonstration, the three conditions in
    its order, oracle-DAgger; a participant cut off before is redone from the start. Its costs are logged as a
    ``cost`` event (:mod:`~mindmeld_lfd.study.costs`)."""
    store, config = ctx.store, ctx.config
    (record, status) = store.participant(config.study, participant_name("test", index))
    if status == "complete":
        return record.participant
    if ctx.model is None:
        raise ConfigError("the test group needs the trained MIND MELD model (fit_mindmeld first)")
    with metering() as meter:
        _run_test_participant(ctx, index, record, status, meter)
    return record.participant


def _record(ctx: StudyContext, trial: TrialRecord) -> None:
    with section("store"):
        ctx.store.record_trial(ctx.config.study, trial)


def _run_test_participant(ctx: StudyContext, index: int, record, status: str, meter) -> None:
    store, config, scene, oracle = ctx.store, ctx.config, ctx.scene, ctx.oracle
    study, name = config.study, record.participant
    with section("store"):
        store.begin_participant(study, name, reset=status == "in_progress")
    teacher = ctx.teacher("test", index)
    for task in ctx.task_set.tasks:
        started = datetime.now(UTC)
        with section("calibration"):
            labels = calibration.label_task(teacher, task, config.seed, name)
        _record(ctx, calibration.trial_record(name, task, labels, started, datetime.now(UTC)))
    with section("store"):
        person = calibration_dataset(store, study, ctx.task_set, [name], what=f"participant {name}")
    with section("meld"):
        embedding = ctx.model.embed(person)
    with section("store"):
        store.record_embedding(study, EmbeddingRecord(name, "calibration", tuple(np.asarray(embedding.w, float))))
    with section("meld"):
        corrections = corrected_labels(ctx.model, person, name, embedding.w)
    with section("store"):
        store.record_corrections(study, name, corrections)

    lconfig, policies = config.learner_config(), ctx.directory / "policies"
    started = datetime.now(UTC)
    with section("rollouts"):
        initial, demo = demonstration_transitions(teacher, scene, lconfig, truth=oracle)
    ticks = rollout_ticks(demo, demo.commands, initial.optimal_labels)
    _record(ctx, lfd_trial(name, "demonstration", "none", 0, scene.name, demo, started, ticks))
    pi0 = MeteredPolicy(config.policy_config(index)).fit(initial)
    save_policy(store, config, policies, name, "none", 0, pi0)

    for condition in (*record.condition_order, *(("oracle",) if config.oracle_dagger else ())):
        if condition == "bc":
            learner = Learner(scene, copy_policy(pi0), initial, KeptDemonstrations(teacher), lconfig, oracle)
        elif condition == "dagger":
            learner = dagger(scene, teacher, copy_policy(pi0), initial, lconfig, truth=oracle)
        elif condition == "mindmeld":
            gate = correction_gate(ctx) if config.correction_gate else None
            learner = mindmeld_dagger(
                scene, teacher, ctx.model, embedding, copy_policy(pi0), initial, lconfig, oracle, gate
            )
        else:
            learner = _oracle_learner(ctx, index, name, lconfig)
        for _ in range(config.iterations):
            started = datetime.now(UTC)
            before, before_cpu = meter.totals()
            with section("rollouts"):
                learner.round()
            after, after_cpu = meter.totals()
            n = len(learner.records_)
            run = learner.trajectories_[-1]
            meter.rounds.append(
                {
                    "condition": condition,
                    "iteration": n,
                    "dataset_size": int(len(learner.dataset_)),
                    "labels_added": int(learner.records_[-1].labels_added),
                    "round_s": round(sum(after.values()) - sum(before.values()), 4),
                    "round_cpu_s": round(sum(after_cpu.values()) - sum(before_cpu.values()), 4),
                    **{f"{k}_s": round(after[k] - before[k], 4) for k in ("policy_training", "oracle", "meld")},
                }
            )
            _record(ctx, lfd_trial(name, "evaluation", condition, n, scene.name, run, started, rollout_ticks(run)))
            new = learner.dataset_.select(learner.dataset_.rounds == n)
            if condition == "bc":
                drive = learner.collector.drive_
                ticks = rollout_ticks(drive, new.labels, new.optimal_labels)
                _record(ctx, lfd_trial(name, "demonstration", "bc", n, scene.name, drive, started, ticks))
            else:
                corrected = new.labels if condition == "mindmeld" else None
                ticks = rollout_ticks(run, new.raw_labels, new.optimal_labels, corrected)
                _record(ctx, lfd_trial(name, "rollout", condition, n, scene.name, run, started, ticks))
        save_policy(store, config, policies, name, condition, config.iterations, learner.policy)
    record_cost(store, study, name, meter, "test")
    with section("store"):
        store.mark_complete(study, name)


def _oracle_drive(ctx: StudyContext, lconfig: LearnerConfig) -> CarTrajectory:
    """The oracle's own drive of the scene: the same for every participant, so driven once per process."""
    from mindmeld_lfd.expert.closed_loop import oracle_controller
    from mindmeld_lfd.sim.rollout import rollout

    key = ("oracle_drive", ctx.scene.name, lconfig.time_limit, lconfig.car, lconfig.camera)
    if key not in ctx.shared:
        with section("rollouts"):
            (ctx.shared[key],) = rollout(
                ctx.scene,
                oracle_controller(ctx.oracle),
                car=lconfig.car,
                camera=lconfig.camera,
                time_limit=lconfig.time_limit,
            )
    return ctx.shared[key]


def correction_gate(ctx: StudyContext):
    """The uncertainty gate of the study's MIND MELD model, fitted once per process on the calibration
    participants' labels (the data the model was trained on)."""
    if "gate" not in ctx.shared:
        from mindmeld_lfd.meld.gating import CorrectionGate

        with section("meld"):
            people = ctx.config.participants("calibration")
            data = calibration_dataset(ctx.store, ctx.config.study, ctx.task_set, people, what="the calibration group")
            ctx.shared["gate"] = CorrectionGate().fit(ctx.model, data)
    return ctx.shared["gate"]


def _oracle_learner(ctx: StudyContext, index: int, name: str, lconfig: LearnerConfig) -> Learner:
    """Oracle-DAgger from the oracle's own drive of the scene (the optimal demonstrator's ``pi_0``)."""
    started = datetime.now(UTC)
    own = _oracle_drive(ctx, lconfig)
    initial = Transitions.from_trajectory(own, own.commands, 0, optimal_labels=own.commands)
    ticks = rollout_ticks(own, own.commands, own.commands)
    _record(ctx, lfd_trial(name, "demonstration", "oracle", 0, ctx.scene.name, own, started, ticks))
    policy = MeteredPolicy(ctx.config.policy_config(index)).fit(initial)
    return oracle_dagger(ctx.scene, ctx.oracle, policy, initial, lconfig)


def expected_trials(config: StudyConfig, tasks: int) -> dict[str, int]:
    """How many trials of each kind a complete study holds (``tasks`` calibration tasks per person)."""
    n, test, oracle = config.iterations, config.test_participants, int(config.oracle_dagger)
    return {
        "calibration": (config.calibration_participants + test) * tasks,
        "demonstration": test * (1 + oracle + n),
        "rollout": test * (2 + oracle) * n,
        "evaluation": test * (3 + oracle) * n,
    }
