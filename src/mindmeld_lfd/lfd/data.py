"""The learner's data: labelled states (:class:`Transition`) and the aggregated dataset (:class:`Transitions`).

A rollout is a :class:`~mindmeld_lfd.sim.rollout.CarTrajectory` (imitation-style: ``T + 1`` observations,
``T`` actions; re-exported here as :data:`Trajectory`). Labelling its ``T`` acting states gives
:class:`Transitions`; DAgger's aggregation ``D <- D u D_n`` is :meth:`Transitions.extend`, which returns a
new dataset (the old one is unchanged).

Every label is in wheel degrees (DESIGN.md); a transition keeps the label it is trained on (the teacher's,
or MIND MELD's corrected ``a + d_hat``), the teacher's own label ``a`` and, in simulation, the optimal
label ``o`` (NaN when unknown), so label quality can be measured on the data the learner saw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.car import first_outside_wheel_range
from mindmeld_lfd.sim.rollout import CarTrajectory

Trajectory = CarTrajectory
"""A rollout: ``T + 1`` states (images optional), ``T`` wheel commands, the outcome."""


@dataclass(frozen=True)
class Transition:
    """One labelled state: what the learner sees and the wheel label it is taught there."""

    image: np.ndarray
    """``(H, W, 3)`` uint8 front camera image."""
    kinematics: np.ndarray
    """``(6,)`` float32 ``[x, y, heading, speed, acceleration, yaw_rate]``."""
    label: float
    """The training label, wheel degrees."""
    raw_label: float
    """The teacher's own label ``a_t`` (equal to ``label`` unless corrected)."""
    optimal_label: float
    """The optimal label ``o_t`` (NaN when unknown)."""
    round: int
    """The round that added it (0: the initial demonstration)."""


_FIELDS = ("images", "kinematics", "labels", "raw_labels", "optimal_labels", "rounds")


def _check_wheel_degrees(name: str, values: np.ndarray, unknown: bool) -> None:
    """``Transitions.<name>`` must be wheel degrees in [-540, 540] (``unknown``: NaN allowed, meaning unknown)."""
    if values.dtype.kind not in "fiu":
        raise ConfigError(f"Transitions.{name} must be numbers (wheel degrees), got dtype {values.dtype}")
    i = first_outside_wheel_range(values, missing_ok=unknown)
    if i is not None:
        what = (
            "wheel degrees in [-540, 540], or NaN where unknown" if unknown else "finite wheel degrees in [-540, 540]"
        )
        raise ConfigError(f"Transitions.{name} row {i} is {float(values[i])!r}; {name} must be {what}")


@dataclass(frozen=True, eq=False)
class Transitions:
    """The labelled dataset ``D`` of ``N`` states; every array has ``N`` rows (array-likes such as lists are
    converted with ``np.asarray``). Every label is in wheel degrees, [-540, 540]; ``labels`` and ``raw_labels``
    are finite, ``optimal_labels`` NaN where unknown. A bad field raises :class:`ConfigError` naming it (and
    the first bad row)."""

    images: np.ndarray
    """``(N, H, W, 3)`` uint8."""
    kinematics: np.ndarray
    """``(N, 6)`` float32."""
    labels: np.ndarray
    """``(N,)`` wheel degrees, the targets of training."""
    raw_labels: np.ndarray
    """``(N,)`` wheel degrees, the teacher's own labels ``a_t`` (equal to ``labels`` unless corrected)."""
    optimal_labels: np.ndarray
    """``(N,)`` wheel degrees, the optimal labels ``o_t`` (NaN where unknown)."""
    rounds: np.ndarray
    """``(N,)`` int64, the round each row came from."""

    def __post_init__(self) -> None:
        for name in _FIELDS:  # lists (or any array-like) become arrays; an array is kept as it is (not copied)
            value = getattr(self, name)
            if not isinstance(value, np.ndarray):
                try:
                    object.__setattr__(self, name, np.asarray(value))
                except (TypeError, ValueError):
                    raise ConfigError(f"Transitions.{name} must be an array, got {type(value).__name__}") from None
        for name in _FIELDS[2:]:
            value = getattr(self, name)
            if value.ndim != 1:
                raise ConfigError(f"Transitions.{name} must be (N,), one value per state, got shape {value.shape}")
        if self.images.ndim != 4 or self.images.dtype != np.uint8:
            raise ConfigError(
                f"Transitions.images must be (N, H, W, 3) uint8, got {self.images.shape} {self.images.dtype}"
            )
        if self.kinematics.ndim != 2 or self.kinematics.shape[1:] != (6,):
            raise ConfigError(
                "Transitions.kinematics must be (N, 6) rows of [x, y, heading, speed, acceleration, yaw_rate], "
                f"got {self.kinematics.shape}"
            )
        n = len(self.labels)
        for name in _FIELDS:
            if len(getattr(self, name)) != n:
                raise ConfigError(f"Transitions.{name} has {len(getattr(self, name))} rows, labels has {n}")
        for name in ("labels", "raw_labels", "optimal_labels"):
            _check_wheel_degrees(name, getattr(self, name), unknown=name == "optimal_labels")

    def __len__(self) -> int:
        return int(len(self.labels))

    def __getitem__(self, i: int) -> Transition:
        return Transition(
            self.images[i],
            self.kinematics[i],
            float(self.labels[i]),
            float(self.raw_labels[i]),
            float(self.optimal_labels[i]),
            int(self.rounds[i]),
        )

    @classmethod
    def empty(cls, image_shape=(32, 64, 3)) -> Transitions:
        return cls(
            np.zeros((0, *image_shape), np.uint8),
            np.zeros((0, 6), np.float32),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0),
            np.zeros(0, np.int64),
        )

    @classmethod
    def from_trajectory(
        cls, trajectory: CarTrajectory, labels, round: int, raw_labels=None, optimal_labels=None
    ) -> Transitions:
        """The ``T`` acting states of a rollout (its final state is not acted in) with their labels."""
        if trajectory.images is None:
            raise ConfigError("the rollout has no camera images; roll out with a camera to learn from it")
        t = trajectory.steps
        labels = np.asarray(labels, dtype=float).reshape(-1)
        if labels.shape != (t,):
            raise ConfigError(f"a rollout of {t} steps needs {t} labels, got {labels.shape[0]}")
        raw = labels if raw_labels is None else np.asarray(raw_labels, dtype=float).reshape(t)
        optimal = np.full(t, np.nan) if optimal_labels is None else np.asarray(optimal_labels, dtype=float).reshape(t)
        return cls(
            trajectory.images[:t].copy(),
            trajectory.kinematics[:t].copy(),
            labels.copy(),
            raw.copy(),
            optimal.copy(),
            np.full(t, int(round), np.int64),
        )

    def extend(self, other: Transitions) -> Transitions:
        """``D u D_n``: this dataset with ``other``'s rows appended (a new object)."""
        if len(self) and len(other) and self.images.shape[1:] != other.images.shape[1:]:
            raise ConfigError(f"images of shape {other.images.shape[1:]} cannot join {self.images.shape[1:]}")
        return Transitions(*(np.concatenate([getattr(self, f), getattr(other, f)]) for f in _FIELDS))

    def select(self, mask) -> Transitions:
        return Transitions(*(getattr(self, f)[mask] for f in _FIELDS))
