"""The simulated Reciprocal MIND MELD study (Sec. IV): learning teachers, three conditions, four rounds.

``participants`` synthetic people (default 27) are drawn from a population distribution
(:class:`~mindmeld_lfd.teachers.style_model.PopulationDistribution`) and a learner
distribution (:class:`~mindmeld_lfd.teachers.learning.LearnerDistribution`), each from
the study seed and their index alone, and assigned at random to Cooperative,
Adversarial and None as evenly as possible (between subjects, Sec. IV-B; :func:`assign_conditions`). Each runs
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
from mindmeld_lfd.teachers.interface import Teacher
from mindmeld_lfd.teachers.learning import LearnerDistribution, LearningTeacher
from mindmeld_lfd.teachers.population import SEED_LIMIT, check_seed
from mindmeld_lfd.teachers.style_model import PopulationDistribution
from mindmeld_lfd.teachers.synthetic import Truth

STUDY = "reciprocal-study"
"""The study's name in the store and its config's ``protocol``."""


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
        check_seed(self.seed, "ReciprocalStudyConfig.seed")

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


INPUT_PATHS = ("model", "tasks")
"""The config keys that hold the model and task folders as given: stored for the reader, not compared on a resume
(a folder spelled another way is the same input; ``inputs``, :func:`input_identity`, is compared instead:
:data:`COMPARED_INSTEAD`)."""
COMPARED_INSTEAD = {"inputs": INPUT_PATHS}
"""``study_folder.check_config``'s ``instead`` for a Reciprocal study or power folder; one begun before ``inputs`` was
recorded compares its folders as given, as it did."""


def input_identity(model_dir, tasks, *, teacher_factory: str | None = None, coach: dict | None = None) -> dict:
    """What identifies a Reciprocal study's or power simulation's inputs however their folders are spelled: the
    model's ``config.json`` and ``weights.pt`` (SHA-256, ``meld.model_files.model_identity``; None where
    ``model_dir`` is no model folder) and the calibration tasks' content (SHA-256 of each task's name, rollout
    times and optimal labels, what the study's teachers label); with ``teacher_factory`` (``FILE.py:NAME``) its
    file's (``study.teachers.factory_identity``), with ``coach`` what the coach is built from
    (:func:`coach_identity`). Another model at the same path is another input; the same one under another
    relative path is not."""
    import hashlib

    from mindmeld_lfd.errors import ModelError
    from mindmeld_lfd.meld.model_files import model_identity

    try:
        model = model_identity(model_dir) if str(model_dir) else None
    except ModelError:
        model = None
    digest = hashlib.sha256()
    for task in tasks:
        digest.update(task.name.encode("utf-8"))
        for values in (task.rollout.time, task.rollout.optimal_label):
            digest.update(np.ascontiguousarray(values, dtype=float).tobytes())
    identity = {"model": model, "tasks": digest.hexdigest()}
    if teacher_factory is not None:
        from mindmeld_lfd.study.teachers import factory_identity

        identity["teacher_factory"] = factory_identity(teacher_factory)
    if coach is not None:
        identity["coach"] = coach
    return identity


def coach_identity(model_dir, calibration=None) -> dict:
    """What a simulated study's coach is built from: ``{"calibration": SHA-256}`` of the ``--calibration`` data
    file it is fitted on, else ``{"coach.json": SHA-256}`` of the model folder's coach file (None where there is
    none), so a resume with a coach fitted on other data or an edited ``coach.json`` is another input."""
    from pathlib import Path

    from mindmeld_lfd.provenance import file_sha256
    from mindmeld_lfd.reciprocal.coach_files import COACH_FILE

    if calibration is not None:  # a missing file: None here, refused by the dataset reader when the coach is fitted
        return {"calibration": file_sha256(calibration) if Path(calibration).is_file() else None}
    saved = Path(model_dir) / COACH_FILE
    return {COACH_FILE: file_sha256(saved) if str(model_dir) and saved.is_file() else None}


def study_options(
    config: ReciprocalStudyConfig, model_dir, tasks_dir, teacher_factory: str | None, inputs: dict | None = None
) -> dict:
    """The study's stored config less the coach's summary: what the options alone decide (the model folder as
    given; ``inputs``: :func:`input_identity`), so that a folder holding another study is refused before the model
    and its coach are loaded."""
    return {
        "protocol": STUDY,
        **config.to_dict(),
        "model": str(model_dir),
        "tasks": str(tasks_dir),
        "teacher_factory": teacher_factory,
        **({} if inputs is None else {"inputs": inputs}),
    }


def assign_conditions(participants: int, seed: int) -> list[str]:
    """Random assignment as even as possible: each condition ``participants // 3`` times, and the 1 or 2 people
    left over (a count that is not a multiple of 3) in as many different conditions drawn by ``seed`` (10 people:
    4/3/3, which condition has 4 depends on the seed); the whole list shuffled by ``seed``."""
    rng = np.random.default_rng([check_seed(seed, "the study seed"), 31])
    base = [c for c in CONDITIONS for _ in range(participants // len(CONDITIONS))]
    base += list(rng.choice(CONDITIONS, size=participants - len(base), replace=False))
    return list(rng.permutation(base))


def study_teacher(index: int, config: ReciprocalStudyConfig, truth: Truth) -> LearningTeacher:
    """Study participant ``index``: style, learner and noise seed from the study seed and the index alone."""
    seed = config.seed  # 0..2**32-1: ReciprocalStudyConfig checks it
    style = config.population.draw(np.random.default_rng([seed, 41, index]))
    learner = config.learners.draw(np.random.default_rng([seed, 43, index]))
    noise = int(np.random.default_rng([seed, 47, index]).integers(2**31))
    return LearningTeacher(style, learner, seed=noise, truth=truth)


def true_style(index: int, config: ReciprocalStudyConfig) -> dict:
    """Built-in participant ``index``'s ground truth as plain JSON: the style of round one and how it learns."""
    seed = config.seed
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
    teacher = participant_teacher(index, config, truth, factory)
    return run_rounds(
        teacher,
        participant_name(index),
        tasks,
        model,
        coach,
        condition,
        config.dimensions,
        config.rounds,
        seed=rounds_seed(config.seed, index),
        measure_style=config.measure_style,
    )


FACTORY_SIGNATURE = "NAME(index, truth) -> Teacher"
"""What ``--teacher-factory FILE.py:NAME`` must be for a reciprocal study: called with the participant's index
(0-based) and its :class:`~mindmeld_lfd.teachers.synthetic.Truth`, it returns a
:class:`~mindmeld_lfd.teachers.interface.Teacher`; one with ``hear(instructions)`` (as
:class:`~mindmeld_lfd.teachers.learning.LearningTeacher`) takes the robot's advice between rounds, one without
it labels every round the same way."""


def factory_label(factory) -> str:
    """How a message names a teacher factory: its ``FILE.py:NAME`` as given, or the function's file and name."""
    if isinstance(factory, str):
        return factory
    code = getattr(factory, "__code__", None)
    name = getattr(factory, "__qualname__", None) or type(factory).__name__
    return f"{code.co_filename}:{name}" if code is not None else name


def participant_teacher(index: int, config: ReciprocalStudyConfig, truth: Truth, factory=None) -> Teacher:
    """Participant ``index``'s teacher: the built-in learning teacher (:func:`study_teacher`), or what ``factory``
    (a callable, or its ``FILE.py:NAME``, loaded in the process that runs the person) returns for
    ``(index, truth)``. A factory that raises or returns no :class:`Teacher` is a ConfigError naming the factory
    and the participant (:data:`FACTORY_SIGNATURE`)."""
    if factory is None:
        return study_teacher(index, config, truth)
    label, who = factory_label(factory), participant_name(index)
    if isinstance(factory, str):
        from mindmeld_lfd.study.teachers import load_teacher_factory

        factory = load_teacher_factory(factory)
    try:
        teacher = factory(index, truth)
    except Exception as exc:  # an error in the user's file, not ours
        raise ConfigError(
            f"--teacher-factory {label} raised {type(exc).__name__}: {exc} (making {who} as NAME({index}, truth); "
            f"a reciprocal factory is {FACTORY_SIGNATURE})"
        ) from exc
    if not isinstance(teacher, Teacher):
        raise ConfigError(
            f"--teacher-factory {label} returned {type(teacher).__name__} for {who}, not a Teacher: a reciprocal "
            f"factory is {FACTORY_SIGNATURE} (mindmeld_lfd.teachers.Teacher, e.g. a "
            "mindmeld_lfd.teachers.learning.LearningTeacher, whose hear(instructions) takes the robot's advice)"
        )
    return teacher


def check_teacher_factory(factory, config: ReciprocalStudyConfig, tasks) -> None:
    """Make the first participant's teacher and have it label the first task, as the study will: a factory that
    fails, returns no Teacher or a teacher whose labels are not wheel angles fails here, before anything is
    written (nothing of this trial is kept)."""
    from mindmeld_lfd.study.calibration import label_task

    tasks = list(tasks)
    teacher = participant_teacher(0, config, task_truth(tasks), factory)
    if not tasks:
        return
    who = participant_name(0)
    try:
        label_task(teacher, tasks[0], seed=0, participant=who)
    except ConfigError as error:
        raise ConfigError(f"--teacher-factory {factory_label(factory)}: {error}") from error
    except Exception as exc:  # the user's teacher failed, not our code
        raise ConfigError(
            f"--teacher-factory {factory_label(factory)}: the teacher it made for {who} raised "
            f"{type(exc).__name__}: {exc} labelling {tasks[0].name}"
        ) from exc


def rounds_seed(seed: int, index: int) -> int:
    """The seed :func:`~mindmeld_lfd.reciprocal.rounds.run_rounds` gets for participant ``index``: ``seed * 100 +
    index`` taken modulo ``2**32`` (in range for run_rounds' seed check). Each round's episode seed is
    ``run_rounds seed * 1000 + round``, which the synthetic teacher takes modulo ``2**32`` too, so the modulo here
    changes no built-in person's labels for any seed. Known limitation: person 100 of seed 0 and person 0 of seed 1
    get the same episode seeds (their styles, learners and noise seeds, drawn from the seed and the index, differ);
    changing it would change every recorded study."""
    return (int(seed) * 100 + int(index)) % SEED_LIMIT


def participant_name(index: int) -> str:
    """The pseudonym of study participant ``index``: ``r001``, ``r002``, ..."""
    return f"r{index + 1:03d}"


def simulate_reciprocal_study(model, coach, tasks, config: ReciprocalStudyConfig, teacher_factory=None, jobs: int = 1):
    """Run the study in memory; returns ``(rounds frame, labels frame)``
    (:data:`~mindmeld_lfd.reciprocal.rounds.ROUND_COLUMNS`). :mod:`~mindmeld_lfd.study.reciprocal_runner` runs it into
    the study store instead.

    ``tasks``: the calibration tasks of each round (objects with ``name``, ``scene``, ``rollout``).
    ``teacher_factory`` (:data:`FACTORY_SIGNATURE`, a callable or its ``FILE.py:NAME``) replaces the learning
    teachers (``--teacher-factory``).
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
