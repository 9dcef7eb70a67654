"""A learning synthetic teacher: its style moves between rounds in response to the advice it hears.

Reciprocal MIND MELD coaches the teacher (Sec. III-B); in simulation the teacher is a
:class:`LearningTeacher`, a :class:`~mindmeld_lfd.teachers.synthetic.SyntheticTeacher`
whose gain ``g`` and delay ``tau`` change between rounds. The advice reaches it as
:class:`Instruction` s (what a message says: which dimension, which way, how strongly;
the robot's message table turns into them in :mod:`mindmeld_lfd.reciprocal.feedback`).

After each round, for each instruction heard:

* with probability ``compliance`` (person-specific) the person acts on it and moves
  ``step * strength_factor * (1 + step_noise * N(0, 1))`` in the direction told:
  ``log g`` down for "less", up for "more"; ``tau`` down for "earlier", up for "later".
  ``step`` is person-specific (``log_gain_step`` in log-gain units, ``delay_step`` in
  seconds); ``strength_factor`` is 0 for "keep it up", 0.5 for "a bit", 1 for the plain
  message, 2 for "a lot". Advice that points the wrong way (the Adversarial robot)
  moves the person the wrong way: the teacher does what it is told.
* without advice along a dimension the style drifts: ``N(0, drift^2)`` (``log_gain_drift``,
  ``delay_drift``), the slight change of repeating a task with nobody saying anything.

Everything else about the person (lag, dead-band, noise, lapses) stays as it was.
All draws come from a generator seeded by ``(seed, round)``, so a person's path is the
same whatever else runs.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.teachers.interface import Episode, Observation, Teacher
from mindmeld_lfd.teachers.population import check_seed
from mindmeld_lfd.teachers.style_model import TeacherStyle
from mindmeld_lfd.teachers.synthetic import SyntheticTeacher, Truth

ACTIONS = {"over_under": ("more", "less"), "delay": ("later", "earlier")}
"""Per dimension: (the action that raises it, the one that lowers it)."""
MAX_STEP = {"log_gain_step": 1.0, "delay_step": 1.0}
"""The largest median step a :class:`LearnerDistribution` takes (a plain message moving log g by 1, a factor
e, or the delay by 1 s is already far beyond any person); a :class:`Learner`'s own step may be 10 times it
(a log-normal draw). Beyond them the style would leave the floats (``exp`` of a huge log gain)."""
STRENGTH_FACTORS = (0.0, 0.5, 1.0, 2.0)
"""Step multiplier of strength 0 ("keep it up"), 1 ("a bit"), 2 (plain), 3 ("a lot")."""


@dataclass(frozen=True)
class Instruction:
    """One piece of advice: turn the wheel ``more``/``less`` or react ``earlier``/``later``, ``strength`` 0-3."""

    dimension: str
    action: str
    strength: int

    def __post_init__(self) -> None:
        if self.dimension not in ACTIONS:
            raise ConfigError(f"Instruction.dimension must be one of {sorted(ACTIONS)}, got {self.dimension!r}")
        if self.action not in ACTIONS[self.dimension] + ("keep",):
            raise ConfigError(
                f"Instruction.action for {self.dimension!r} must be one of {ACTIONS[self.dimension] + ('keep',)}, "
                f"got {self.action!r}"
            )
        if self.strength not in range(len(STRENGTH_FACTORS)):
            raise ConfigError(f"Instruction.strength must be 0-3, got {self.strength!r}")


@dataclass(frozen=True)
class Learner:
    """How one person responds to advice (see the module docstring)."""

    compliance: float = 0.85
    """Probability of acting on an instruction in a round."""
    log_gain_step: float = 0.12
    """Move of log g for a plain "turn more/less" (log units)."""
    delay_step: float = 0.08
    """Move of tau for a plain "react earlier/later", seconds."""
    step_noise: float = 0.3
    """Relative spread of a step."""
    log_gain_drift: float = 0.02
    """sd of the log-g random walk per round without advice on over/under."""
    delay_drift: float = 0.01
    """sd of the tau random walk per round without advice on delay, seconds."""

    def __post_init__(self) -> None:
        if not 0 <= self.compliance <= 1:
            raise ConfigError(f"Learner.compliance must be in [0, 1], got {self.compliance!r}")
        for name in ("log_gain_step", "delay_step", "step_noise", "log_gain_drift", "delay_drift"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"Learner.{name} must be a finite number >= 0, got {value!r}")
            if value > 10 * MAX_STEP.get(name, math.inf):
                raise ConfigError(f"Learner.{name} must be <= {10 * MAX_STEP[name]:g}, got {value!r}")


@dataclass(frozen=True)
class LearnerDistribution:
    """Distributions the learners of a population are drawn from: compliance uniform on
    ``[compliance_low, compliance_high]``; both steps log-normal (median, log-sd); drift and step noise fixed."""

    compliance_low: float = 0.6
    compliance_high: float = 1.0
    log_gain_step_median: float = 0.12
    delay_step_median: float = 0.08
    step_log_sd: float = 0.3
    step_noise: float = 0.3
    log_gain_drift: float = 0.02
    delay_drift: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ConfigError(f"LearnerDistribution.{f.name} must be a finite number, got {value!r}")
        if not 0 <= self.compliance_low <= self.compliance_high <= 1:
            raise ConfigError(
                f"LearnerDistribution needs 0 <= compliance_low <= compliance_high <= 1, got "
                f"[{self.compliance_low!r}, {self.compliance_high!r}]"
            )
        for f in fields(self):
            if not f.name.startswith("compliance_") and getattr(self, f.name) < 0:
                raise ConfigError(f"LearnerDistribution.{f.name} must be >= 0, got {getattr(self, f.name)!r}")
        for name, largest in (*((f"{k}_median", v) for k, v in MAX_STEP.items()), ("step_log_sd", 1.0)):
            if getattr(self, name) > largest:
                raise ConfigError(f"LearnerDistribution.{name} must be <= {largest:g}, got {getattr(self, name)!r}")

    def _step(self, name: str, rng: np.random.Generator) -> float:
        """A log-normal step about ``NAME_median``, capped at a :class:`Learner`'s largest (the far tail only:
        10x the largest median, z > 2.3 at the largest log-sd; never at the defaults)."""
        median = getattr(self, f"{name}_median")
        return float(min(10 * MAX_STEP[name], median * math.exp(self.step_log_sd * rng.standard_normal())))

    def draw(self, rng: np.random.Generator) -> Learner:
        return Learner(
            compliance=float(rng.uniform(self.compliance_low, self.compliance_high)),
            log_gain_step=self._step("log_gain_step", rng),
            delay_step=self._step("delay_step", rng),
            step_noise=self.step_noise,
            log_gain_drift=self.log_gain_drift,
            delay_drift=self.delay_drift,
        )


def respond(style: TeacherStyle, learner: Learner, instructions, rng: np.random.Generator) -> TeacherStyle:
    """The style after one round of ``instructions`` (the module docstring's rule; a pure function of the draws)."""
    told = {i.dimension: i for i in instructions}
    log_gain, delay = style.log_gain, style.delay
    for dimension, step, drift in (
        ("over_under", learner.log_gain_step, learner.log_gain_drift),
        ("delay", learner.delay_step, learner.delay_drift),
    ):
        draws = rng.random(), rng.standard_normal()  # fixed order per dimension, advice or not
        instruction = told.get(dimension)
        if instruction is None:
            move = drift * draws[1]
        elif instruction.action == "keep" or draws[0] >= learner.compliance:
            move = 0.0
        else:
            sign = 1.0 if instruction.action == ACTIONS[dimension][0] else -1.0
            size = step * STRENGTH_FACTORS[instruction.strength] * max(0.0, 1.0 + learner.step_noise * draws[1])
            move = sign * size
        if dimension == "over_under":
            log_gain += move
        else:
            delay += move
    return replace(style, gain=float(math.exp(log_gain)), delay=float(delay))


class LearningTeacher(Teacher):
    """A synthetic person who learns from advice between rounds; the same :class:`Teacher` interface.

    ``hear(instructions)`` ends a round: the style moves (:func:`respond`) and the next
    episodes are labelled with the new style. ``styles_`` lists the style of every round
    so far (round one first).
    """

    def __init__(self, style: TeacherStyle, learner: Learner = Learner(), seed: int = 0, truth: Truth | None = None):
        if not isinstance(learner, Learner):
            raise ConfigError(f"LearningTeacher needs a Learner, got {type(learner).__name__}")
        self.learner, self.seed = learner, check_seed(seed, "LearningTeacher.seed")
        self._teacher = SyntheticTeacher(style, seed=seed, truth=truth)
        self.styles_ = [style]

    @property
    def style(self) -> TeacherStyle:
        """The style of the current round."""
        return self.styles_[-1]

    @property
    def round_(self) -> int:
        """The current round, 1-based."""
        return len(self.styles_)

    def with_truth(self, truth: Truth) -> LearningTeacher:
        """The same person, at the same point of learning, with another privileged channel."""
        other = LearningTeacher(self.styles_[0], self.learner, self.seed, truth)
        other.styles_ = list(self.styles_)
        other._teacher = SyntheticTeacher(self.style, seed=self._round_seed(), truth=truth)
        return other

    def _round_seed(self) -> int:
        return int(np.random.default_rng([self.seed, 7, self.round_]).integers(2**31))

    def hear(self, instructions=()) -> TeacherStyle:
        """Take this round's advice (an iterable of :class:`Instruction`; empty = none); returns the new style."""
        instructions = list(instructions)
        for instruction in instructions:
            if not isinstance(instruction, Instruction):
                raise ConfigError(f"LearningTeacher.hear takes Instructions, got {type(instruction).__name__}")
        rng = np.random.default_rng([self.seed, 5, self.round_])
        new = respond(self.style, self.learner, instructions, rng)
        self.styles_.append(new)
        self._teacher = SyntheticTeacher(new, seed=self._round_seed(), truth=self._teacher.truth)
        return new

    def begin_episode(self, episode: Episode) -> None:
        self._teacher.begin_episode(episode)

    def act(self, observation: Observation) -> float:
        return self._teacher.act(observation)

    def end_episode(self) -> None:
        self._teacher.end_episode()
