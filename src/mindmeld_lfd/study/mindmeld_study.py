"""The MIND MELD study protocol (MIND MELD Alg. 1, Sec. V-C..V-E), written once against the teacher interface.

1. **Calibration group**: each person labels the calibration tasks (:mod:`~mindmeld_lfd.study.calibration`);
   MIND MELD is trained on their labels of the non-practice tasks, read back from the store
   (:func:`fit_mindmeld`).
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
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass, field, fields, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.lfd import (
    Demonstrations,
    Learner,
    LearnerConfig,
    Policy,
    PolicyConfig,
    Transitions,
    copy_policy,
    dagger,
    demonstration_transitions,
    mindmeld_dagger,
    oracle_dagger,
)
from mindmeld_lfd.sim.rollout import CarTrajectory
from mindmeld_lfd.store import (
    EmbeddingRecord,
    ParticipantRecord,
    PolicyRecord,
    StudyRecord,
    StudyStore,
    TickSeries,
    TrialRecord,
)
from mindmeld_lfd.study import calibration
from mindmeld_lfd.study.calibration_data import (
    calibration_dataset,
    corrected_labels,
    record_mindmeld_derivations,
)
from mindmeld_lfd.study.costs import MeteredPolicy, metering, record_cost, section
from mindmeld_lfd.study.counterbalance import condition_orders
from mindmeld_lfd.study.teachers import make_teacher, participant_name, true_style
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet
from mindmeld_lfd.teachers import Truth
from mindmeld_lfd.teachers.population import check_seed

PROTOCOL = "mindmeld-study"
STORE_FILE = "study.db"


@dataclass(frozen=True)
class StudyConfig:
    """A simulated MIND MELD study; saved as ``DIR/config.json`` and as the store's study config."""

    study: str = PROTOCOL
    """The study's name in the store."""
    calibration_participants: int = 76
    test_participants: int = 42
    iterations: int = 12
    """``N``, iterations per condition after the initial demonstration."""
    scene: str = "test_1"
    """The test scene (fixed before any result is seen; do not tune it)."""
    seed: int = 0
    task_seed: int = 0
    """Seed of the calibration task set (``CalibrationConfig.seed``)."""
    teacher_factory: str | None = None
    """``FILE.py:NAME``: ``NAME(participant_id, seed) -> Teacher`` for every participant (None: built-in)."""
    policy_epochs: int = PolicyConfig().epochs
    policy_min_updates: int = PolicyConfig().min_updates
    meld_epochs: int = 50
    """MIND MELD's ``max_epochs`` (``min_epochs`` is clipped to it)."""
    time_limit: float | None = None
    """Seconds per drive of the test scene (None: the scene's)."""
    correction_gate: bool = False
    """MIND MELD-DAgger trains on the uncertainty-gated corrections ``a_t + g_t d_hat_t``
    (:class:`~mindmeld_lfd.meld.gating.CorrectionGate`, fitted on the calibration participants' data) instead of
    the paper's plain ``a_t + d_hat_t``."""
    censored_corrections: bool = False
    """MIND MELD-DAgger's policy reads a corrected label whose teacher label sat at the lock as a bound, not a
    point target (``PolicyConfig.censored_corrections``); the other conditions' labels are unchanged by it."""
    warm_trainable: str = PolicyConfig().warm_trainable
    """What a warm round of every condition's policy trains (``PolicyConfig.warm_trainable``): ``last_conv`` (the
    default), ``all`` (every layer; the former default) or ``head``; docs/lfd.md has their cost and goals."""
    oracle_dagger: bool = True
    """After the three conditions, oracle-DAgger (condition ``oracle``: the upper bound of the report, not a
    condition of the study); False leaves it out (~20 % of a test participant's CPU seconds)."""

    def __post_init__(self) -> None:
        for name in ("calibration_participants", "test_participants"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ConfigError(f"StudyConfig.{name} must be an integer >= 1, got {getattr(self, name)!r}")
        if not (isinstance(self.policy_min_updates, int) and self.policy_min_updates >= 0):
            raise ConfigError(
                f"StudyConfig.policy_min_updates must be an integer >= 0, got {self.policy_min_updates!r}"
            )
        for name in ("seed", "task_seed"):  # a larger seed would alias a smaller one (see check_seed)
            check_seed(getattr(self, name), f"StudyConfig.{name}")
        for name in ("iterations", "policy_epochs", "meld_epochs"):  # no iteration: no policy is ever evaluated
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ConfigError(f"StudyConfig.{name} must be an integer >= 1, got {getattr(self, name)!r}")
        PolicyConfig(warm_trainable=self.warm_trainable)  # a bad value fails here, naming the field
        if self.time_limit is not None and not self.time_limit > 0:
            raise ConfigError(
                f"StudyConfig.time_limit must be > 0 seconds (leave it out for the scene's), got {self.time_limit!r}"
            )

    def to_dict(self) -> dict:
        return {"protocol": PROTOCOL, **asdict(self)}

    @classmethod
    def from_dict(cls, data: dict) -> StudyConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})

    def participants(self, group: str) -> list[str]:
        n = self.calibration_participants if group == "calibration" else self.test_participants
        return [participant_name(group, i) for i in range(n)]

    def group_size(self, group: str) -> int:
        return self.calibration_participants if group == "calibration" else self.test_participants

    def policy_config(self, index: int) -> PolicyConfig:
        """Test participant ``index``'s policy (one seed per person, shared by its conditions)."""
        return PolicyConfig(
            epochs=self.policy_epochs,
            min_updates=self.policy_min_updates,
            seed=self.seed * 100 + index,
            censored_corrections=self.censored_corrections,
            warm_trainable=self.warm_trainable,
        )

    def learner_config(self) -> LearnerConfig:
        return LearnerConfig(rounds=self.iterations, time_limit=self.time_limit, seed=self.seed)


# ---------------------------------------------------------------- the study in the store
def ensure_study(store: StudyStore, config: StudyConfig, task_set: CalibrationTaskSet) -> None:
    """Add the study and every participant (test participants with their counterbalanced order); a no-op when
    they are already there with the same config."""
    record = calibration.study_record(task_set, config.study, config.seed)
    store.add_study(StudyRecord(config.study, "mindmeld", {**record.config, **config.to_dict()}, config.seed))
    builtin = config.teacher_factory is None
    records = []
    for group in ("calibration", "test"):
        n = config.group_size(group)
        orders = condition_orders(n, config.seed) if group == "test" else [()] * n
        for i, (name, order) in enumerate(zip(config.participants(group), orders, strict=True)):
            style = true_style(group, n, config.seed, i) if builtin else None
            records.append(ParticipantRecord(name, group, tuple(order), style, synthetic=True))
    store.add_participants(config.study, records)


def truth_for(task_set: CalibrationTaskSet, oracle) -> Truth:
    """The privileged channel of a synthetic participant: the calibration tasks' optimal labels and the oracle."""
    return Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks}, oracle=oracle)


def meld_config(config: StudyConfig):
    from mindmeld_lfd.meld import MindMeldConfig

    return MindMeldConfig(
        seed=config.seed,
        label_scale=(540.0,),
        action_low=(-540.0,),
        action_high=(540.0,),
        max_epochs=config.meld_epochs,
        min_epochs=min(MindMeldConfig().min_epochs, config.meld_epochs),
        progress=False,
    )


def fit_mindmeld(store: StudyStore, config: StudyConfig, task_set: CalibrationTaskSet, directory: Path):
    """MIND MELD trained on the calibration group's trials, saved in ``directory`` (loaded from there when a
    previous run saved it: the fit is deterministic under the seed, so a resumed run gets the same model)."""
    from mindmeld_lfd.meld import MindMeld

    directory = Path(directory)
    if (directory / "complete").is_file():
        return MindMeld.load(directory)
    wall, cpu = time.perf_counter(), time.process_time()
    dataset = calibration_dataset(store, config.study, task_set, config.participants("calibration"))
    model = MindMeld(meld_config(config)).fit(dataset)
    cost = {"wall_s": round(time.perf_counter() - wall, 3), "cpu_s": round(time.process_time() - cpu, 3)}
    partial = directory.with_name(directory.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    model.save(partial)
    (partial / "complete").write_text(json.dumps({"participants": len(dataset.participants), **cost}) + "\n")
    shutil.rmtree(directory, ignore_errors=True)
    partial.rename(directory)
    return model


def correct_calibration_labels(store: StudyStore, config: StudyConfig, task_set: CalibrationTaskSet, model) -> int:
    """After the fit: the calibration group's learned embeddings recorded (source ``training``), and MIND MELD's
    corrections of the calibration labels of every participant whose embedding is recorded and whose trials
    lack them; return how many trials were filled. A test participant's own run fills theirs when embedded."""
    calibration_group, test_group = config.participants("calibration"), config.participants("test")
    return record_mindmeld_derivations(store, config.study, task_set, model, calibration_group, test_group)


# ---------------------------------------------------------------- trial records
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
