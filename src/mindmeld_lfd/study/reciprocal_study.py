"""The simulated Reciprocal MIND MELD study (Sec. IV): learning teachers, three conditions, four rounds.

``participants`` synthetic people (default 27) are drawn from a population distribution
(:class:`~mindmeld_lfd.teachers.style_model.PopulationDistribution`) and a learner
distribution (:class:`~mindmeld_lfd.teachers.learning.LearnerDistribution`), each from
the study seed and their index alone, and assigned at random to Cooperative,
Adversarial and None in equal numbers (between subjects, Sec. IV-B). Each runs
:func:`~mindmeld_lfd.reciprocal.rounds.run_rounds`. People are independent, so they
fan out over processes (joblib) when ``jobs > 1``.
"""

from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.reciprocal.feedback import CONDITIONS, DIMENSION_CHOICES
from mindmeld_lfd.teachers.learning import LearnerDistribution, LearningTeacher
from mindmeld_lfd.teachers.style_model import PopulationDistribution
from mindmeld_lfd.teachers.synthetic import Truth


@dataclass(frozen=True)
class ReciprocalStudyConfig:
    """Settings of the simulated study (saved beside its results)."""

    participants: int = 27
    rounds: int = 4
    dimensions: str = "over_under"
    """What the robot talks about: 'over_under' (the paper), 'delay' or 'both'."""
    seed: int = 0
    population: PopulationDistribution = field(default_factory=PopulationDistribution)
    learners: LearnerDistribution = field(default_factory=LearnerDistribution)
    measure_style: bool = True
    """Also measure DTW over/under and delay each round (Appendix Fig. 3)."""

    def __post_init__(self) -> None:
        check_design(self.participants, self.rounds)
        for name in ("participants", "rounds", "seed"):  # numpy integers too, stored as JSON
            if isinstance(getattr(self, name), numbers.Integral):
                object.__setattr__(self, name, int(getattr(self, name)))
        if not isinstance(self.population, PopulationDistribution):
            raise ConfigError(f"population must be a PopulationDistribution, got {type(self.population).__name__}")
        if not isinstance(self.learners, LearnerDistribution):
            raise ConfigError(f"learners must be a LearnerDistribution, got {type(self.learners).__name__}")
        if self.dimensions not in DIMENSION_CHOICES:
            raise ConfigError(f"dimensions must be one of {', '.join(DIMENSION_CHOICES)}, got {self.dimensions!r}")

    def to_dict(self) -> dict:
        return asdict(self)


MIN_ROUNDS = 2
"""Feedback happens between rounds, so a study has at least two."""


def check_design(participants, rounds, participants_name: str = "participants", rounds_name: str = "rounds") -> None:
    """Refuse fewer people than conditions or fewer than :data:`MIN_ROUNDS` rounds (whole numbers); the names are
    what the message calls them (the CLI passes its options, ``--participants`` and ``--rounds``)."""
    for name, value, least, why in (
        (participants_name, participants, len(CONDITIONS), "one per condition"),
        (rounds_name, rounds, MIN_ROUNDS, "feedback happens between rounds"),
    ):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ConfigError(f"{name} must be a whole number >= {least}, got {value!r}")
        if value < least:
            raise ConfigError(f"{name} must be >= {least} ({why}), got {value}")


def assign_conditions(participants: int, seed: int) -> list[str]:
    """Balanced random assignment: each condition ``participants / 3`` times (the rest drawn), shuffled by ``seed``."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 31])
    base = [c for c in CONDITIONS for _ in range(participants // len(CONDITIONS))]
    base += list(rng.choice(CONDITIONS, size=participants - len(base), replace=False))
    return list(rng.permutation(base))


def study_teacher(index: int, config: ReciprocalStudyConfig, truth: Truth) -> LearningTeacher:
    """Study participant ``index``: style, learner and noise seed from the study seed and the index alone."""
    seed = int(config.seed) & 0xFFFFFFFF
    style = config.population.draw(np.random.default_rng([seed, 41, index]))
    learner = config.learners.draw(np.random.default_rng([seed, 43, index]))
    noise = int(np.random.default_rng([seed, 47, index]).integers(2**31))
    return LearningTeacher(style, learner, seed=noise, truth=truth)


def true_style(index: int, config: ReciprocalStudyConfig) -> dict:
    """Built-in participant ``index``'s ground truth as plain JSON: the style of round one and how it learns."""
    seed = int(config.seed) & 0xFFFFFFFF
    style = config.population.draw(np.random.default_rng([seed, 41, index]))
    learner = config.learners.draw(np.random.default_rng([seed, 43, index]))
    return {
        **{k: float(v) for k, v in asdict(style).items()},
        "log_gain": float(style.log_gain),
        "learner": {k: float(v) for k, v in asdict(learner).items()},
    }


def task_truth(tasks) -> Truth:
    """The privileged channel of a synthetic participant: each calibration task's optimal labels."""
    return Truth(recorded={t.name: t.rollout.optimal_label for t in tasks})


def run_participant(index: int, model, coach, tasks, config: ReciprocalStudyConfig, condition: str, factory=None):
    """Participant ``index`` through every round in ``condition``
    (:class:`~mindmeld_lfd.reciprocal.rounds.RoundsResult`)."""
    from mindmeld_lfd.reciprocal.rounds import run_rounds  # torch: imported when a study runs, not to check a config

    truth = task_truth(tasks)
    teacher = factory(index, truth) if factory else study_teacher(index, config, truth)
    return run_rounds(
        teacher,
        participant_name(index),
        tasks,
        model,
        coach,
        condition,
        config.dimensions,
        config.rounds,
        seed=config.seed * 100 + index,
        measure_style=config.measure_style,
    )


def participant_name(index: int) -> str:
    """The pseudonym of study participant ``index``: ``r001``, ``r002``, ..."""
    return f"r{index + 1:03d}"


def simulate_reciprocal_study(model, coach, tasks, config: ReciprocalStudyConfig, teacher_factory=None, jobs: int = 1):
    """Run the study in memory; returns ``(rounds frame, labels frame)``
    (:data:`~mindmeld_lfd.reciprocal.rounds.ROUND_COLUMNS`). :mod:`~mindmeld_lfd.study.reciprocal_runner` runs it into
    the study store instead.

    ``tasks``: the calibration tasks of each round (objects with ``name``, ``scene``, ``rollout``).
    ``teacher_factory(index, truth) -> teacher`` replaces the learning teachers (``--teacher-factory``).
    """
    tasks = list(tasks)
    if not tasks:
        raise ConfigError("the study needs at least one calibration task per round")
    conditions = assign_conditions(config.participants, config.seed)
    args = [(i, model, coach, tasks, config, conditions[i], teacher_factory) for i in range(config.participants)]
    if jobs > 1:
        from joblib import Parallel, delayed

        results = Parallel(n_jobs=jobs)(delayed(run_participant)(*a) for a in args)
    else:
        results = [run_participant(*a) for a in args]
    return (
        pd.concat([r.rounds for r in results], ignore_index=True),
        pd.concat([r.labels for r in results], ignore_index=True),
    )
