"""Robot feedback from the distance to the boundary (Reciprocal MIND MELD, Sec. III-B, Table I, Appendix).

``|epsilon|`` along a semantic dimension is put into the quartiles of the calibration
participants' ``|epsilon|`` (Q1 = the 25 % closest to the boundary). The robot speaks
the message of a quartile (texts in ``messages.json``, Table I's wording):

* **Cooperative**: the person's own quartile and true direction (an over-corrector in
  Q3 hears "You are over-correcting. Please turn the wheel less.");
* **Adversarial**: the reversed quartile (Q1 <-> Q4, Q2 <-> Q3, Table I) and the
  opposite direction, so that following the advice moves the person away from ``w*``
  (an over-corrector close to the boundary hears that they under-correct a lot and
  should turn a lot more). Table I gives the reversed quartiles; the reversed direction
  is our reading of "feedback that is opposite of Cooperative";
* **None**: says nothing.

"That is better but..." (Appendix) is put before the message when the person moved
the way the robot wants since the last round -- ``|epsilon|`` fell (Cooperative) or rose
(Adversarial) -- and is not yet where the robot wants them (Q1 for Cooperative, Q4 for
Adversarial). Over/under is the paper's dimension; ``delay`` ("react earlier / later")
is the extension; ``dimensions`` picks ``over_under``, ``delay`` or ``both`` (both
messages, over/under first).

Every ``epsilon`` and quartile edge must be a finite number: NaN or infinity is a
:class:`~mindmeld_lfd.errors.ModelError`, never a quartile. A dimension along which a
person's own labels carry no information (labels that never move show no timing) is
given as ``epsilon = None``: the robot says so (``no_information`` in ``messages.json``)
instead of placing the person in a quartile.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.teachers.learning import Instruction

CONDITIONS = ("cooperative", "adversarial", "none")
DIMENSION_CHOICES = {"over_under": ("over_under",), "delay": ("delay",), "both": ("over_under", "delay")}
DIRECTIONS = {"over_under": ("over", "under"), "delay": ("late", "early")}
"""Per dimension: (the name of a positive epsilon, of a negative one)."""
_ACTION_OF = {"over": "less", "under": "more", "late": "earlier", "early": "later"}
"""What a message about a direction tells the person to do."""


def check_finite(value, what: str) -> float:
    """``value`` as a float, or a :class:`ModelError` naming ``what`` when it is not a finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be a finite number, got {value!r}") from None
    if not np.isfinite(number):
        raise ModelError(
            f"{what} must be a finite number, got {number!r}; a NaN or infinite epsilon comes from a broken "
            f"embedding or coach file: embed the person again, or refit the coach"
        )
    return number


@cache
def load_messages() -> dict:
    """The message table shipped with the package (``reciprocal/messages.json``)."""
    text = resources.files("mindmeld_lfd.reciprocal").joinpath("messages.json").read_text(encoding="utf-8")
    return json.loads(text)


MIN_CALIBRATION_PARTICIPANTS = 4
"""The fewest calibration participants whose ``epsilon`` make the quartiles of Table I (the boundaries alone
would do with 3); the coach checks it before anything is trained (``train --semantic``)."""


def quartile_edges(calibration_epsilon) -> np.ndarray:
    """The three inner edges (25th, 50th, 75th percentile) of the calibration participants' ``|epsilon|``."""
    values = np.abs(np.asarray(calibration_epsilon, float).reshape(-1))
    if not np.isfinite(values).all():
        raise ModelError(
            f"the calibration participants' epsilons hold {int(np.sum(~np.isfinite(values)))} value(s) that are "
            f"not finite (NaN or inf); quartile edges need finite epsilons: leave those participants out or refit "
            f"the coach"
        )
    if len(values) < MIN_CALIBRATION_PARTICIPANTS:
        raise ModelError(
            f"quartiles need the epsilon of at least {MIN_CALIBRATION_PARTICIPANTS} calibration participants, "
            f"got {len(values)}"
        )
    return np.quantile(values, [0.25, 0.5, 0.75])


def quartile_of(epsilon: float, edges) -> int:
    """1..4: the quartile of ``|epsilon|`` (an edge value belongs to the lower quartile)."""
    value = check_finite(epsilon, "epsilon")
    edges = np.asarray(edges, float).reshape(-1)
    if edges.shape != (3,) or not np.isfinite(edges).all() or np.any(np.diff(edges) < 0):
        raise ModelError(
            f"quartile edges must be three finite, ascending numbers (the 25/50/75 % points), got {edges.tolist()}"
        )
    return int(np.searchsorted(edges, abs(value), side="left")) + 1


def spoken_quartile(quartile: int, condition: str) -> int:
    """The quartile whose message the robot speaks: the same (Cooperative) or reversed (Adversarial)."""
    if condition == "adversarial":
        return 5 - quartile
    return quartile


def direction_of(epsilon: float, dimension: str) -> str:
    """``over``/``under`` or ``late``/``early``: the side of the boundary ``epsilon`` is on (0 counts as negative)."""
    positive, negative = DIRECTIONS[dimension]
    return positive if check_finite(epsilon, f"epsilon along {dimension!r}") > 0 else negative


def message_for(dimension: str, quartile: int, direction: str, messages: dict | None = None) -> str:
    """The text for a spoken quartile 1..4 and a direction (Q1's text has no direction)."""
    messages = messages or load_messages()
    entry = messages[dimension][str(quartile)]
    return entry if isinstance(entry, str) else entry[direction]


@dataclass(frozen=True)
class DimensionAdvice:
    """What the robot concluded along one dimension."""

    dimension: str
    epsilon: float
    """NaN when the person's labels carry no information along this dimension (then quartile and direction are
    None and the message says so)."""
    quartile: int | None
    """The person's true quartile of ``|epsilon|`` (1 = closest 25 % of the calibration participants)."""
    direction: str | None
    """The side the person is on: over/under, late/early."""
    message: str | None
    """What is said about this dimension (None in the None condition)."""
    better_but: bool
    spoken_quartile: int | None = None
    """The quartile whose message was spoken (reversed by the Adversarial robot); None when silent."""
    said_direction: str | None = None
    """The direction the message names (the opposite one from the Adversarial robot); None when silent."""

    @property
    def instruction(self) -> Instruction | None:
        """What the message tells the person to do, as a learning teacher hears it (None when silent)."""
        if self.spoken_quartile is None:
            return None
        if self.spoken_quartile == 1:
            return Instruction(self.dimension, "keep", 0)
        return Instruction(self.dimension, _ACTION_OF[self.said_direction], self.spoken_quartile - 1)


@dataclass(frozen=True)
class Advice:
    """The robot's feedback after one round: the message spoken (None = silence) and the reasons."""

    message: str | None
    dimensions: dict[str, DimensionAdvice]

    @property
    def instructions(self) -> list[Instruction]:
        """The message as :class:`~mindmeld_lfd.teachers.learning.Instruction` s (empty when silent)."""
        return [d.instruction for d in self.dimensions.values() if d.instruction is not None]


class QuartileAdvisor:
    """Table I as an estimator: ``QuartileAdvisor(condition, dimensions).fit(calibration_epsilons)``.

    ``fit`` takes dimension -> the calibration participants' epsilons and learns ``edges_``
    (dimension -> the three quartile edges of ``|epsilon|``); :meth:`advise` maps a person's
    epsilons (and those of the previous round) to :class:`Advice`.
    """

    def __init__(self, condition: str = "cooperative", dimensions: str = "over_under", messages: dict | None = None):
        if condition not in CONDITIONS:
            raise ConfigError(f"unknown condition {condition!r}; use one of {', '.join(CONDITIONS)}")
        if dimensions not in DIMENSION_CHOICES:
            raise ConfigError(f"unknown dimensions {dimensions!r}; use one of {', '.join(DIMENSION_CHOICES)}")
        self.condition, self.dimensions, self.messages = condition, dimensions, messages

    def fit(self, calibration_epsilons: dict) -> QuartileAdvisor:
        missing = [d for d in DIMENSION_CHOICES[self.dimensions] if d not in calibration_epsilons]
        if missing:
            raise ModelError(f"QuartileAdvisor.fit: no calibration epsilons for {missing}; give dimension -> values")
        edges = {}
        for d in DIMENSION_CHOICES[self.dimensions]:
            try:
                edges[d] = quartile_edges(calibration_epsilons[d])
            except ModelError as exc:
                raise ModelError(f"QuartileAdvisor.fit, dimension {d!r}: {exc}") from None
        self.edges_ = edges
        return self

    def advise(self, epsilon: dict, previous: dict | None = None) -> Advice:
        """Feedback for a person whose signed distances are ``epsilon`` (dimension -> float) this round.

        ``previous``: the same for the last round (None in round one: no "That is better but...").
        ``epsilon[dimension] = None``: the person's labels carry no information along that dimension (labels that
        never move show no timing); the robot says so (the message table's ``no_information``) and places them in
        no quartile. A NaN or infinite epsilon is a :class:`ModelError`.
        """
        if not hasattr(self, "edges_"):
            raise ModelError("this QuartileAdvisor is not fitted yet; call fit(calibration_epsilons)")
        messages = self.messages or load_messages()
        parts, texts = {}, []
        for dimension, edges in self.edges_.items():
            if dimension not in epsilon:
                raise ModelError(f"QuartileAdvisor.advise: no epsilon for {dimension!r}")
            if epsilon[dimension] is None:
                text = None if self.condition == "none" else messages["no_information"][dimension]
                parts[dimension] = DimensionAdvice(dimension, float("nan"), None, None, text, False)
                if text is not None:
                    texts.append(text)
                continue
            value = check_finite(epsilon[dimension], f"epsilon along {dimension!r}")
            quartile = quartile_of(value, edges)
            direction = direction_of(value, dimension)
            if self.condition == "none":
                parts[dimension] = DimensionAdvice(dimension, value, quartile, direction, None, False)
                continue
            spoken = spoken_quartile(quartile, self.condition)
            said_direction = direction
            if self.condition == "adversarial":
                positive, negative = DIRECTIONS[dimension]
                said_direction = negative if direction == positive else positive
            better = False
            before = None if previous is None else previous.get(dimension)
            if before is not None:
                before = abs(check_finite(before, f"last round's epsilon along {dimension!r}"))
            if before is not None and spoken != 1:
                better = abs(value) < before if self.condition == "cooperative" else abs(value) > before
            text = message_for(dimension, spoken, said_direction, messages)
            if better:
                text = f"{messages['better_but']}{messages['join']}{text}"
            parts[dimension] = DimensionAdvice(
                dimension, value, quartile, direction, text, better, spoken, said_direction
            )
            texts.append(text)
        return Advice(messages["join"].join(texts) if texts else None, parts)
