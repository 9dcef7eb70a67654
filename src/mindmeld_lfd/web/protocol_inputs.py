"""A protocol's settings (``serve --protocol``, the full study's options) checked, and the files they name loaded.

:func:`load_inputs` runs before the server opens its store: a bad setting or file is refused while no database
exists yet; :func:`~mindmeld_lfd.web.protocols.make_protocol` takes what it gave.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study import calibration, person_study, reciprocal_person
from mindmeld_lfd.study.study_config import StudyConfig

PROTOCOLS = (calibration.PROTOCOL, person_study.PROTOCOL, reciprocal_person.PROTOCOL)
"""The protocols ``serve --protocol`` runs."""


@dataclass(frozen=True)
class StudyOptions:
    """The full study's settings (``serve --protocol mindmeld-study``): the simulated study's config fields."""

    iterations: int = 12
    policy_epochs: int = StudyConfig().policy_epochs
    policy_min_updates: int = StudyConfig().policy_min_updates
    meld_epochs: int = 50
    time_limit: float | None = None
    practice_seconds: float = 60.0
    meld_model: str | None = None
    """A saved MIND MELD model (``mindmeld-lfd train --out``); default: fitted on the calibration group."""
    coach: str | None = None
    """Reciprocal: the coach file of ``meld_model`` (``Coach.save``); default: ``coach.json`` in ``meld_model``
    (``train --semantic`` writes it there), refused at start when there is none; a coach fitted on another model is
    refused at start."""
    rounds: int = 4
    """Reciprocal: rounds of calibration tasks."""
    dimensions: str = "over_under"
    """Reciprocal: what the robot talks about (``over_under``, ``delay``, ``both``)."""

    def study_config(self, study: str, seed: int, task_seed: int) -> StudyConfig:
        return StudyConfig(
            study=study,
            iterations=self.iterations,
            seed=seed,
            task_seed=task_seed,
            policy_epochs=self.policy_epochs,
            policy_min_updates=self.policy_min_updates,
            meld_epochs=self.meld_epochs,
            time_limit=self.time_limit,
        )


@dataclass(frozen=True)
class ProtocolInputs:
    """A protocol's settings checked and the files they name loaded (:func:`load_inputs`)."""

    study_config: StudyConfig | None = None
    """The full study's config (``--protocol mindmeld-study``)."""
    model: object | None = None
    """``--meld-model``, loaded."""
    coach: object | None = None
    """``--coach``, loaded (Reciprocal)."""
    coach_file: str | None = None
    """The coach's file: ``--coach``, or ``coach.json`` of ``--meld-model`` without it (Reciprocal)."""


def check_drives(config: StudyConfig, practice_seconds: float) -> None:
    """Build the learner configs the full study drives with (its rounds', the free practice drive's) before
    anyone is served, so that their own checks run now; named by the options that set them."""
    for option, seconds in (("--time-limit", config.time_limit), ("--practice-seconds", practice_seconds)):
        if seconds is not None and not (isinstance(seconds, int | float) and math.isfinite(seconds) and seconds > 0):
            raise ConfigError(f"{option} {seconds!r}: give a finite number of seconds > 0")
    dataclasses.replace(config.learner_config(), time_limit=practice_seconds)


def load_inputs(name: str, study: str, task_seed: int, seed: int, options: StudyOptions | None) -> ProtocolInputs:
    """Check protocol ``name``'s settings and load the files they name (``--meld-model``, ``--coach``).

    Called before the server opens its store and serves anyone: a bad setting or file is a user error
    (:class:`~mindmeld_lfd.errors.MindMeldError`) that leaves no database behind, not a failure after a
    calibration group has run."""
    if name not in PROTOCOLS:
        raise ConfigError(f"--protocol must be one of {', '.join(PROTOCOLS)}, got {name!r}")
    if name == calibration.PROTOCOL:
        return ProtocolInputs()
    from mindmeld_lfd.meld import MindMeld

    options = options or StudyOptions()
    if name == person_study.PROTOCOL:
        config = options.study_config(study, seed, task_seed)
        check_drives(config, options.practice_seconds)
        model = None if options.meld_model is None else MindMeld.load(options.meld_model)
        return ProtocolInputs(study_config=config, model=model)
    from mindmeld_lfd.meld.model_files import check_model_directory
    from mindmeld_lfd.reciprocal.coach import Coach
    from mindmeld_lfd.reciprocal.coach_files import COACH_FILE

    if options.meld_model is None:
        raise ConfigError("--protocol reciprocal-study needs --meld-model DIR and --coach FILE")
    check_model_directory(options.meld_model)  # a mistyped or wrong folder is said so before its coach.json is sought
    coach_file = options.coach
    if coach_file is None:  # the coach train --semantic writes beside the model
        beside = Path(options.meld_model) / COACH_FILE
        if not beside.is_file():
            raise ConfigError(
                f"--protocol reciprocal-study needs --coach FILE: --meld-model {options.meld_model} has no "
                f"{COACH_FILE} (mindmeld-lfd train --semantic writes it there)"
            )
        coach_file = str(beside)
    if options.rounds < 2:
        raise ConfigError(f"--rounds must be >= 2 (feedback comes between rounds), got {options.rounds}")
    model, coach = MindMeld.load(options.meld_model), Coach.read(coach_file)
    coach.advisor("cooperative", options.dimensions)  # an unfitted coach or unknown --dimensions fail here
    size, space = int(model.config.embedding_dim), int(coach.perfect_embedding_.size)
    if size != space:
        raise ConfigError(
            f"--coach {coach_file} was fitted in a {space}-dimensional embedding space, but --meld-model "
            f"{options.meld_model} has {size}-dimensional embeddings; give the coach fitted on this model"
        )
    # against the model served, wherever the coach file lies; last, so that a coach file that does not say which
    # model it is of warns only once nothing else refuses it
    coach.check_model(coach_file, options.meld_model)
    return ProtocolInputs(model=model, coach=coach, coach_file=coach_file)
