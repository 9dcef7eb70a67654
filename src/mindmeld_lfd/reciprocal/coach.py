"""The coach: ``w*``, both boundaries and the quartiles, fitted once on a model's calibration participants.

:class:`Coach` ties Sec. III together for one fitted MIND MELD model: the perfect
demonstrator (:mod:`~mindmeld_lfd.reciprocal.perfect`), the boundaries through it
(:mod:`~mindmeld_lfd.reciprocal.boundaries`) and the calibration participants'
``epsilon`` that the quartiles of Table I come from
(:mod:`~mindmeld_lfd.reciprocal.feedback`). It is saved as one JSON file
(``coach.json``, beside the model by ``mindmeld-lfd train --semantic``) so that
advice for a new person needs only the model and that person's labels.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.reciprocal.boundaries import DIMENSIONS, SemanticAxes, StyleBoundary, fit_semantic_axes
from mindmeld_lfd.reciprocal.feedback import MIN_CALIBRATION_PARTICIPANTS, Advice, QuartileAdvisor
from mindmeld_lfd.reciprocal.perfect import PerfectDemonstrator

COACH_FILE = "coach.json"
_KIND = "mindmeld-lfd reciprocal coach"


def check_calibration_size(participants, source: str, remedy: str = "") -> None:
    """A :class:`ConfigError` unless ``participants`` holds at least :data:`MIN_CALIBRATION_PARTICIPANTS`
    (``remedy``: what else the user could do, appended to the message)."""
    n = len(participants)
    if n < MIN_CALIBRATION_PARTICIPANTS:
        raise ConfigError(
            f"{source}: only {n} participant(s); the coach (the quartiles of Table I) needs the calibration data "
            f"of at least {MIN_CALIBRATION_PARTICIPANTS} participants{remedy}"
        )


class Coach:
    """``Coach(starts, steps, C, seed).fit(model, calibration, styles=None)``.

    ``styles``: where the over/under and delay categories come from: None = the DTW
    measures of ``calibration`` (:func:`mindmeld_lfd.style.measures.measure_dataset`),
    or a frame of true styles of synthetic people. Learns ``perfect_embedding_``,
    ``predicted_correction_`` (mean ``|d_hat|`` at ``w*``, label units), ``axes_``
    (:class:`~mindmeld_lfd.reciprocal.boundaries.SemanticAxes`), ``calibration_epsilon_``
    (dimension -> participant -> signed epsilon) and ``labels_from_``.
    """

    def __init__(self, starts: int = 4, steps: int = 200, C: float = 1.0, seed: int = 0):
        self.starts, self.steps, self.C, self.seed = starts, steps, C, seed

    def fit(self, model, calibration, styles: pd.DataFrame | None = None) -> Coach:
        check_calibration_size(calibration.participants, calibration.source)
        perfect = PerfectDemonstrator(self.starts, self.steps, seed=self.seed).fit(model, calibration)
        if styles is None:
            from mindmeld_lfd.style.measures import measure_dataset

            styles, self.labels_from_ = measure_dataset(calibration), "dtw"
        else:
            self.labels_from_ = "true styles"
        embeddings = calibration_embeddings(model, calibration)
        self.perfect_embedding_ = perfect.perfect_embedding_
        self.predicted_correction_ = perfect.predicted_correction_
        self.axes_ = fit_semantic_axes(embeddings, styles, perfect.perfect_embedding_, C=self.C, seed=self.seed)
        names = list(embeddings)
        w = np.stack([embeddings[p] for p in names])
        self.calibration_epsilon_ = {
            d: dict(zip(names, map(float, self.axes_.epsilon(w, d)), strict=True)) for d in DIMENSIONS
        }
        return self

    def _check_fitted(self):
        if not hasattr(self, "axes_"):
            raise ModelError("this Coach is not fitted yet; call fit(model, calibration) or Coach.load(path)")

    def epsilon(self, w) -> dict[str, float]:
        """Dimension -> signed distance of embedding ``w`` to that boundary."""
        self._check_fitted()
        w = np.asarray(getattr(w, "w", w), float).reshape(-1)
        if w.shape != self.perfect_embedding_.shape:
            raise ModelError(f"embedding has {w.size} values; the coach's space has {self.perfect_embedding_.size}")
        return {d: float(self.axes_.epsilon(w, d)) for d in DIMENSIONS}

    def advisor(self, condition: str = "cooperative", dimensions: str = "over_under") -> QuartileAdvisor:
        """A :class:`QuartileAdvisor` for ``condition`` with the quartiles of the calibration participants."""
        self._check_fitted()
        calibration = {d: np.array(list(v.values())) for d, v in self.calibration_epsilon_.items()}
        return QuartileAdvisor(condition, dimensions).fit(calibration)

    def advise(self, w, previous_w=None, condition: str = "cooperative", dimensions: str = "over_under") -> Advice:
        """Table I feedback for embedding ``w`` (and last round's, for "That is better but...")."""
        previous = None if previous_w is None else self.epsilon(previous_w)
        return self.advisor(condition, dimensions).advise(self.epsilon(w), previous)

    # ------------------------------------------------------------ files
    def to_dict(self) -> dict:
        self._check_fitted()
        return {
            "kind": _KIND,
            "version": 1,
            "settings": {"starts": self.starts, "steps": self.steps, "C": self.C, "seed": self.seed},
            "perfect_embedding": self.perfect_embedding_.tolist(),
            "predicted_correction": self.predicted_correction_,
            "normals": {d: b.normal_.tolist() for d, b in self.axes_.boundaries.items()},
            "spearman": self.axes_.spearman,
            "signed_spearman": self.axes_.signed_spearman,
            "labels_from": self.labels_from_,
            "calibration_epsilon": self.calibration_epsilon_,
        }

    @classmethod
    def from_dict(cls, data: dict, source: str = "coach") -> Coach:
        if not isinstance(data, dict) or data.get("kind") != _KIND:
            raise ConfigError(f"{source}: not a coach file (no kind {_KIND!r}); write one with Coach.save")
        try:
            coach = cls(**data["settings"])
            star = np.asarray(data["perfect_embedding"], float)
            boundaries = {d: StyleBoundary.from_normal(data["normals"][d], star) for d in DIMENSIONS}
            coach.perfect_embedding_ = star
            coach.predicted_correction_ = float(data["predicted_correction"])
            coach.axes_ = SemanticAxes(star, boundaries, dict(data["spearman"]), dict(data["signed_spearman"]))
            coach.labels_from_ = str(data["labels_from"])
            coach.calibration_epsilon_ = {
                d: {str(p): float(v) for p, v in data["calibration_epsilon"][d].items()} for d in DIMENSIONS
            }
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{source}: coach file is missing or has a bad field ({exc})") from None
        return coach

    def save(self, path) -> Path:
        """Write the coach as JSON to ``path`` (a file, or a model folder: ``coach.json`` in it)."""
        path = Path(path)
        if path.is_dir():
            path = path / COACH_FILE
        path.write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")
        return path

    @classmethod
    def load(cls, path) -> Coach:
        path = Path(path)
        if path.is_dir():
            path = path / COACH_FILE
        if not path.exists():
            raise ConfigError(
                f"{path}: no coach file; train with `mindmeld-lfd train --semantic` or give --calibration DATA"
            )
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}: not valid JSON ({exc})") from None
        return cls.from_dict(data, str(path))


def calibration_embeddings(model, calibration) -> dict[str, np.ndarray]:
    """The embedding of each participant of ``calibration``: the model's training embedding for a training
    participant, else inferred from their calibration tasks (:meth:`MindMeld.embed`)."""
    trained = model.embeddings_
    out = {}
    for person in calibration.participants:
        if person in trained:
            out[person] = trained[person]
        else:
            out[person] = model.embed(calibration.subset(participants=[person])).w
    return out
