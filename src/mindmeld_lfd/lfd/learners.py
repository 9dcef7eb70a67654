"""Learners in rounds (MIND MELD Sec. V-C, Alg. 1 lines 8-11): collect, extend the dataset, update.

One code path, :class:`Learner`, with a pluggable way to collect a round's labelled states:

- :class:`Corrections` -- the robot-centric conditions: the current policy ``pi_n`` drives the scene and a
  :mod:`label source <mindmeld_lfd.lfd.labels>` labels the visited states: **DAgger** (the teacher),
  **MIND MELD-DAgger** (the teacher's labels mapped to ``a + d_hat``), **oracle-DAgger** (optimal labels);
- :class:`Demonstrations` -- **BC** (human-centric): the teacher drives the scene again and its commands
  are the labels.

Round ``n`` (``n = 1 .. N``): roll out ``pi_{n-1}`` (its evaluation is the round's result: the person
watches it), collect ``D_n``, aggregate ``D <- D u D_n`` with the initial demonstration and every earlier
round, retrain ``pi_n`` (warm-started from ``pi_{n-1}`` unless the policy config says otherwise).
``pi_0`` is trained on the initial demonstration alone (:func:`initial_policy`), and the same ``pi_0``
starts all of one person's conditions.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, replace

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.lfd.data import Transitions
from mindmeld_lfd.lfd.evaluate import Evaluation
from mindmeld_lfd.lfd.labels import CorrectedLabels, LabelSource, OracleLabels, TeacherLabels, optimal_labels
from mindmeld_lfd.lfd.policy import Policy, is_whole_number
from mindmeld_lfd.sim.camera import CameraConfig
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.rollout import CarTrajectory, rollout
from mindmeld_lfd.sim.scene import Scene
from mindmeld_lfd.teachers.drive import teacher_controller
from mindmeld_lfd.teachers.interface import Episode, Teacher


@dataclass(frozen=True)
class LearnerConfig:
    """How rounds are run (the policy's own training is :class:`~mindmeld_lfd.lfd.policy.PolicyConfig`)."""

    rounds: int = 8
    """``N``, the number of iterations after the initial demonstration."""
    camera: CameraConfig = CameraConfig()
    car: CarConfig = CarConfig()
    time_limit: float | None = None
    """Seconds per rollout (default: the scene's)."""
    seed: int = 0
    """Episode seeds given to the teacher are derived from it (a synthetic teacher's noise)."""
    explorations: int = 0
    """Extra rollouts per round of the policy with ``exploration_noise`` added to its commands, batched with
    nothing else; their visited states are labelled too (robot-centric collectors only). More states near
    the policy's own, at the cost of more labels: oracle-DAgger's default (:func:`oracle_dagger`)."""
    exploration_noise: float = 30.0
    """Standard deviation of the white noise on the exploring rollouts' commands, wheel degrees."""
    crash_trim: float = 0.0
    """Seconds of labels dropped before a rollout's collision: a label given in the last moment before an
    unavoidable crash says nothing about how to drive (the oracle's swings from one lock to the other
    there), yet it sits beside the states the policy must get right (0: keep every label)."""

    def __post_init__(self) -> None:
        if not (is_whole_number(self.rounds) and self.rounds >= 0):
            raise ConfigError(f"LearnerConfig.rounds must be an integer >= 0, got {self.rounds!r}")
        if not (is_whole_number(self.explorations) and self.explorations >= 0):
            raise ConfigError(f"LearnerConfig.explorations must be an integer >= 0, got {self.explorations!r}")
        limit = self.time_limit
        if limit is not None and not (
            isinstance(limit, (int, float, np.integer, np.floating))
            and not isinstance(limit, (bool, np.bool_))
            and np.isfinite(limit)
            and limit > 0
        ):
            raise ConfigError(
                f"LearnerConfig.time_limit must be a finite number of seconds > 0 (None: the scene's), got {limit!r}"
            )
        if not (np.isfinite(self.exploration_noise) and self.exploration_noise >= 0):
            raise ConfigError(f"LearnerConfig.exploration_noise must be >= 0 degrees, got {self.exploration_noise!r}")
        if not (np.isfinite(self.crash_trim) and self.crash_trim >= 0):
            raise ConfigError(f"LearnerConfig.crash_trim must be >= 0 seconds, got {self.crash_trim!r}")


@dataclass(frozen=True)
class RoundRecord:
    """One iteration: how ``pi_{n-1}`` drove, and what was added to the dataset."""

    iteration: int
    evaluation: Evaluation
    labels_added: int
    dataset_size: int
    label_mae: float
    """Mean |training label - optimal| over this round's labels, degrees (NaN without the truth)."""
    label_bias: float
    """Mean (training label - optimal): positive = labels turn further left than optimal."""
    raw_mae: float
    """The same for the teacher's own labels (before any correction)."""
    raw_bias: float
    collect_seconds: float = float("nan")
    """CPU seconds of the round's rollouts (evaluation and exploring) and labels."""
    fit_seconds: float = float("nan")
    """CPU seconds of the round's retraining."""

    def to_dict(self) -> dict:
        return {**self.__dict__, "evaluation": self.evaluation.to_dict()}


def _error(labels: np.ndarray, optimal: np.ndarray) -> tuple[float, float]:
    keep = np.isfinite(optimal)
    if not keep.any():
        return float("nan"), float("nan")
    d = labels[keep] - optimal[keep]
    return float(np.mean(np.abs(d))), float(np.mean(d))


def kept_steps(run: CarTrajectory, crash_trim: float) -> int:
    """How many of a rollout's labelled states are kept: all, less the last ``crash_trim`` seconds before a
    collision."""
    if not run.collided or crash_trim <= 0:
        return run.steps
    return max(0, run.steps - int(round(crash_trim / run.dt)))


def demonstrate(
    teacher: Teacher, scene: Scene, config: LearnerConfig = LearnerConfig(), name="demonstration", seed: int = 0
) -> CarTrajectory:
    """The teacher drives ``scene`` (through the teacher interface), camera images recorded."""
    teacher.begin_episode(Episode(name=name, scene=scene, dt=config.car.dt, mode="live", seed=seed))
    try:
        (run,) = rollout(
            scene,
            teacher_controller(teacher, config.car.dt),
            1,
            car=config.car,
            camera=config.camera,
            time_limit=config.time_limit,
        )
    finally:
        teacher.end_episode()
    return run


def demonstration_transitions(
    teacher: Teacher, scene: Scene, config: LearnerConfig = LearnerConfig(), truth=None, round: int = 0, name=None
) -> tuple[Transitions, CarTrajectory]:
    """A demonstration as labelled states: the teacher's commands are the labels (``truth``: an oracle whose
    optimal labels are kept beside them, for measuring)."""
    name = name or ("demonstration" if round == 0 else f"demonstration-{round}")
    run = demonstrate(teacher, scene, config, name, seed=config.seed * 1009 + round)
    optimal = None if truth is None else optimal_labels(truth, run)
    labelled = Transitions.from_trajectory(run, run.commands, round, optimal_labels=optimal)
    return labelled.select(slice(0, kept_steps(run, config.crash_trim))), run


def initial_policy(policy: Policy, initial: Transitions) -> Policy:
    """``pi_0``: ``policy`` trained on the initial demonstration (returns ``policy``)."""
    return policy.fit(initial)


class Corrections:
    """Robot-centric collection: label the states the policy visited (DAgger, MIND MELD-DAgger, oracle-DAgger)."""

    def __init__(self, source: LabelSource, name: str = "dagger"):
        self.source, self.name = source, name

    def collect(self, learner: Learner, run: CarTrajectory, iteration: int) -> Transitions:
        seed = learner.config.seed * 1009 + iteration
        labels, raw = self.source.labels(run, f"{self.name}-{iteration}", seed)
        optimal = None if learner.truth is None else optimal_labels(learner.truth, run)
        new = Transitions.from_trajectory(run, labels, iteration, raw_labels=raw, optimal_labels=optimal)
        return new.select(slice(0, kept_steps(run, learner.config.crash_trim)))


class Demonstrations:
    """Human-centric collection (BC): the teacher drives again; its commands are the labels."""

    def __init__(self, teacher: Teacher):
        self.teacher = teacher

    def collect(self, learner: Learner, run: CarTrajectory, iteration: int) -> Transitions:
        new, _ = demonstration_transitions(self.teacher, learner.scene, learner.config, learner.truth, iteration)
        return new


class Learner:
    """Rounds of collect, extend, update from ``pi_0`` (a policy already fitted on ``initial``).

    ``truth``: an oracle used only to measure label quality (kept beside the labels, never trained on
    unless the collector is oracle-DAgger's). ``dataset_`` is the aggregated ``D``, ``records_`` one
    :class:`RoundRecord` per iteration.
    """

    def __init__(
        self,
        scene: Scene,
        policy: Policy,
        initial: Transitions,
        collector,
        config: LearnerConfig = LearnerConfig(),
        truth=None,
    ):
        if policy.rounds_ == 0:
            raise ConfigError("the learner starts from pi_0: fit the policy on the initial demonstration first")
        self.scene, self.policy, self.collector, self.config, self.truth = scene, policy, collector, config, truth
        self.dataset_ = initial
        self.records_: list[RoundRecord] = []
        self.trajectories_: list[CarTrajectory] = []

    def roll_out(self) -> CarTrajectory:
        """The current policy drives the scene once (with the camera)."""
        cfg = self.config
        (run,) = rollout(
            self.scene, self.policy.controller(), 1, car=cfg.car, camera=cfg.camera, time_limit=cfg.time_limit
        )
        return run

    def explore(self, iteration: int) -> list[CarTrajectory]:
        """``config.explorations`` rollouts of the policy with seeded white noise on its commands (batched)."""
        cfg = self.config
        if cfg.explorations == 0 or not isinstance(self.collector, Corrections):
            return []
        act = self.policy.controller()
        rng = np.random.default_rng([cfg.seed, iteration, 7])

        def noisy(seen, t):
            return act(seen, t) + rng.normal(0.0, cfg.exploration_noise, len(seen.active))

        return rollout(self.scene, noisy, cfg.explorations, car=cfg.car, camera=cfg.camera, time_limit=cfg.time_limit)

    def round(self) -> RoundRecord:
        """One iteration: roll out, collect ``D_n`` (with the exploring rollouts' states), ``D <- D u D_n``,
        retrain."""
        iteration = len(self.records_) + 1
        started = time.process_time()
        run = self.roll_out()
        new = self.collector.collect(self, run, iteration)
        for extra in self.explore(iteration):
            new = new.extend(self.collector.collect(self, extra, iteration))
        self.dataset_ = self.dataset_.extend(new)
        collected = time.process_time()
        self.policy.fit(self.dataset_)
        fitted = time.process_time()
        mae, bias = _error(new.labels, new.optimal_labels)
        raw_mae, raw_bias = _error(new.raw_labels, new.optimal_labels)
        record = RoundRecord(
            iteration,
            Evaluation.of(run),
            len(new),
            len(self.dataset_),
            mae,
            bias,
            raw_mae,
            raw_bias,
            collected - started,
            fitted - collected,
        )
        self.records_.append(record)
        self.trajectories_.append(replace(run, images=None))
        return record

    def run(self, rounds: int | None = None) -> list[RoundRecord]:
        """``rounds`` iterations (default: the config's); returns every record so far."""
        for _ in range(self.config.rounds if rounds is None else rounds):
            self.round()
        return self.records_


# ---------------------------------------------------------------- the four conditions
def bc(scene, teacher, policy, initial, config=LearnerConfig(), truth=None) -> Learner:
    """Behavioural cloning: a new demonstration per round, retrain on all demonstrations."""
    return Learner(scene, policy, initial, Demonstrations(teacher), config, truth)


def dagger(scene, teacher, policy, initial, config=LearnerConfig(), truth=None) -> Learner:
    """DAgger: the teacher's corrective labels on the policy's rollouts."""
    return Learner(scene, policy, initial, Corrections(TeacherLabels(teacher, scene), "dagger"), config, truth)


def mindmeld_dagger(
    scene, teacher, model, embedding, policy, initial, config=LearnerConfig(), truth=None, gate=None
) -> Learner:
    """MIND MELD-DAgger: DAgger whose labels are mapped to ``a + d_hat`` with the teacher's embedding
    (``gate``: a fitted :class:`~mindmeld_lfd.meld.gating.CorrectionGate`, ``a + g d_hat``)."""
    source = CorrectedLabels(TeacherLabels(teacher, scene), model, embedding, gate)
    return Learner(scene, policy, initial, Corrections(source, "mindmeld"), config, truth)


def oracle_dagger(scene, oracle, policy, initial, config=LearnerConfig()) -> Learner:
    """Oracle-DAgger (the upper bound): optimal labels on the policy's rollouts."""
    return Learner(scene, policy, initial, Corrections(OracleLabels(oracle), "oracle"), config, oracle)


def copy_policy(policy: Policy) -> Policy:
    """An independent copy (config, weights, rounds): one ``pi_0`` for each of a person's conditions."""
    return copy.deepcopy(policy)
