"""Populations of synthetic teachers and their recorded calibration data.

:class:`Population` draws ``n`` styles from a :class:`PopulationDistribution`;
:func:`record_calibration` has every person label every calibration rollout
through the teacher interface and returns the dataset (exchange format, see
:mod:`mindmeld_lfd.tasks.dataset`) and the true styles beside it.

Practice tasks: all 16 calibration tasks are recorded, practice tasks included
(people label them too; the exchange format has no practice column). Training
code skips them by name: ``task_set.practice_tasks`` (the first four, MIND MELD
Sec. V-C) lists them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.tasks.dataset import from_frame, task_rows
from mindmeld_lfd.teachers.style_model import STYLE_FIELDS, PopulationDistribution, TeacherStyle
from mindmeld_lfd.teachers.synthetic import SyntheticTeacher, Truth, replay_labels

"""The robot's state at each step, kept in the recorded dataset: m, m, rad, m/s, wheel degrees, command degrees."""


SEED_LIMIT = 2**32
"""Every seed of a population, a study and the participants derived from it is a whole number in
``0..SEED_LIMIT - 1`` (``0..2**32-1``): numpy draws from 32-bit words, so a larger seed would alias a smaller
one, and the policy seeds derived from a study seed stay within torch's range."""


def check_seed(seed, what: str = "seed") -> int:
    """``seed`` as an ``int``, or a ConfigError naming ``what`` when it is not a whole number in ``0..2**32-1``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= int(seed) < SEED_LIMIT:
        raise ConfigError(f"{what} must be a whole number in 0..{SEED_LIMIT - 1} (0..2**32-1), got {seed!r}")
    return int(seed)


def participant_name(index: int) -> str:
    return f"p{index + 1:03d}"


@dataclass(frozen=True)
class Population:
    """``n`` synthetic people; person ``i`` is drawn from ``seed`` and ``i`` alone (a prefix is stable)."""

    n: int
    seed: int = 0
    distribution: PopulationDistribution = PopulationDistribution()

    def __post_init__(self) -> None:
        if not (isinstance(self.n, (int, np.integer)) and self.n >= 1):
            raise ConfigError(f"Population.n must be an integer >= 1, got {self.n!r}")
        check_seed(self.seed, "Population.seed")

    @property
    def participants(self) -> list[str]:
        return [participant_name(i) for i in range(self.n)]

    @property
    def styles(self) -> list[TeacherStyle]:
        return [self.distribution.draw(np.random.default_rng([int(self.seed), 1, i])) for i in range(self.n)]

    def teacher(self, index: int, truth: Truth | None = None) -> SyntheticTeacher:
        """Person ``index`` as a teacher (its noise seed is derived from the population seed)."""
        if not 0 <= index < self.n:
            raise ConfigError(f"participant index {index} out of range 0..{self.n - 1}")
        style = self.distribution.draw(np.random.default_rng([int(self.seed), 1, index]))
        noise_seed = int(np.random.default_rng([int(self.seed), 2, index]).integers(2**31))
        return SyntheticTeacher(style, seed=noise_seed, truth=truth)

    def styles_frame(self) -> pd.DataFrame:
        """One row per person: ``participant``, every :class:`TeacherStyle` field, ``log_gain`` and ``tau``."""
        styles = self.styles
        frame = pd.DataFrame({"participant": self.participants})
        for name in STYLE_FIELDS:
            frame[name] = [getattr(s, name) for s in styles]
        frame["log_gain"] = [s.log_gain for s in styles]
        frame["tau"] = [s.delay for s in styles]
        return frame


def record_calibration(population: Population, task_set, seed: int = 0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every person labels every calibration rollout of ``task_set``; returns ``(dataset frame, styles frame)``.

    The dataset frame is in the exchange format (validated; ``label_0`` the
    person's wheel, ``truth_0`` the optimal label, ``state_*`` the robot's
    state, see :data:`mindmeld_lfd.tasks.dataset.STATE_COLUMNS`). ``seed`` is the episode seed of every
    rollout, so the same population labels differently under another seed.
    """
    tasks = list(task_set.tasks)
    if not tasks:
        raise ConfigError("the task set has no calibration tasks to label")
    truth = Truth(recorded={t.name: t.rollout.optimal_label for t in tasks})
    parts = [
        record_teacher(population.teacher(index, truth), participant, tasks, seed)
        for index, participant in enumerate(population.participants)
    ]
    frame = from_frame(pd.concat(parts, ignore_index=True), "recorded calibration").table
    return frame, population.styles_frame()


def record_teacher(teacher, participant: str, tasks, seed: int = 0) -> pd.DataFrame:
    """One teacher labels every calibration task of ``tasks`` through the interface: the exchange-format rows
    (not yet validated) of ``participant``. The teacher must know each task's optimal labels (its ``Truth``)."""
    parts = [
        task_rows(
            participant, task.name, task.rollout, replay_labels(teacher, task.scene, task.name, task.rollout, seed)
        )
        for task in tasks
    ]
    return pd.concat(parts, ignore_index=True)


def simulate_population_calibration(
    n: int, seed: int, task_set, distribution: PopulationDistribution = PopulationDistribution()
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``n`` synthetic people from ``seed`` label ``task_set``: ``(dataset frame, styles frame)``.

    The frame goes straight into :func:`mindmeld_lfd.tasks.dataset.from_frame` /
    ``write_dataset``; the styles frame is what ``styles.parquet`` holds.
    """
    return record_calibration(Population(n, seed, distribution), task_set, seed)
