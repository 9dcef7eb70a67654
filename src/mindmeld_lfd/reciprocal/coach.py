"""The coach: ``w*``, both boundaries and the quartiles, fitted once on a model's calibration participants.

:class:`Coach` ties Sec. III together for one fitted MIND MELD model: the perfect
demonstrator (:mod:`~mindmeld_lfd.reciprocal.perfect`), the boundaries through it
(:mod:`~mindmeld_lfd.reciprocal.boundaries`) and the calibration participants'
``epsilon`` that the quartiles of Table I come from
(:mod:`~mindmeld_lfd.reciprocal.feedback`). It is saved as one JSON file
(``coach.json``, beside the model by ``mindmeld-lfd train --semantic``) so that
advice for a new person needs only the model and that person's labels; saving, reading and the check that
a coach file belongs to its model are :mod:`~mindmeld_lfd.reciprocal.coach_files`' (the base class
:class:`~mindmeld_lfd.reciprocal.coach_files.CoachFile`).

The calibration data are the model's training data
(:mod:`~mindmeld_lfd.reciprocal.calibration_participants`).
People whose style measure along a dimension is NaN (labels that never move show no timing)
are left out of that dimension's boundary and quartiles (``left_out_`` says who and why).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ModelError
from mindmeld_lfd.reciprocal.boundaries import DIMENSIONS, fit_semantic_axes, style_values
from mindmeld_lfd.reciprocal.calibration_participants import calibration_embeddings, check_calibration_size
from mindmeld_lfd.reciprocal.coach_files import CoachFile
from mindmeld_lfd.reciprocal.feedback import MIN_CALIBRATION_PARTICIPANTS, Advice, QuartileAdvisor, check_finite
from mindmeld_lfd.reciprocal.perfect import PerfectDemonstrator
from mindmeld_lfd.teachers.population import check_seed


class Coach(CoachFile):
    """``Coach(starts, steps, C, seed).fit(model, calibration, styles=None, membership="match")``.

    ``calibration``: the model's training data (see
    :func:`~mindmeld_lfd.reciprocal.calibration_participants.calibration_embeddings` for ``membership``); under
    ``membership="match"`` its tasks that the model was not trained on (a fit's practice tasks) are left out of
    everything, named in ``untrained_tasks_`` and :meth:`notes`.
    ``styles``: where the over/under and delay categories come from: None = the DTW
    measures of ``calibration`` (:func:`mindmeld_lfd.style.participants.measure_dataset`),
    or a frame of true styles of synthetic people. Learns ``perfect_embedding_``,
    ``predicted_correction_`` (mean ``|d_hat|`` at ``w*``, label units), ``axes_``
    (:class:`~mindmeld_lfd.reciprocal.boundaries.SemanticAxes`), ``calibration_epsilon_``
    (dimension -> participant -> signed epsilon), ``left_out_`` (dimension -> participant -> why they
    are not in that dimension's boundary and quartiles: a NaN style measure), ``labels_from_`` and
    ``model_identity_`` (the model's files, :func:`~mindmeld_lfd.meld.model_files.model_identity`; None
    until the model is saved or when it was never saved).
    """

    def __init__(self, starts: int = 4, steps: int = 200, C: float = 1.0, seed: int = 0):
        self.starts, self.steps, self.C, self.seed = starts, steps, C, seed

    def fit(self, model, calibration, styles: pd.DataFrame | None = None, membership: str = "match") -> Coach:
        check_seed(self.seed, "Coach.seed")
        check_calibration_size(calibration.participants, calibration.source)
        self.untrained_tasks_ = []
        if membership == "match":  # the model's training data may be the dataset less its practice tasks
            from mindmeld_lfd.meld.identity import without_untrained_tasks

            calibration, self.untrained_tasks_ = without_untrained_tasks(
                getattr(model, "fingerprints_", None), calibration
            )
        embeddings = calibration_embeddings(model, calibration, membership)
        perfect = PerfectDemonstrator(self.starts, self.steps, seed=self.seed).fit(model, calibration)
        if styles is None:
            from mindmeld_lfd.style.participants import measure_dataset

            styles, self.labels_from_ = measure_dataset(calibration), "dtw"
        else:
            self.labels_from_ = "true styles"
        self.perfect_embedding_ = perfect.perfect_embedding_
        self.predicted_correction_ = perfect.predicted_correction_
        self.axes_ = fit_semantic_axes(embeddings, styles, perfect.perfect_embedding_, C=self.C, seed=self.seed)
        notes = styles.attrs.get("notes", {})
        self.calibration_epsilon_, self.left_out_ = {}, {}
        for d in DIMENSIONS:
            # a person without a measure along d (labels that never move show no timing) says nothing about where
            # d's quartiles lie: left out of them, as fit_semantic_axes leaves them out of the boundary
            values = style_values(styles, d)
            measured = [p for p in embeddings if p in values.index and np.isfinite(values[p])]
            self.left_out_[d] = {
                p: str(notes.get(p) or f"no {d} style value") for p in embeddings if p not in set(measured)
            }
            w = np.stack([embeddings[p] for p in measured])
            self.calibration_epsilon_[d] = dict(zip(measured, map(float, self.axes_.epsilon(w, d)), strict=True))
            if len(measured) < MIN_CALIBRATION_PARTICIPANTS:
                raise ModelError(
                    f"{calibration.source}: only {len(measured)} participant(s) have a {d!r} style measure "
                    f"({len(self.left_out_[d])} left out: {self.left_out_[d]}); the quartiles need "
                    f"{MIN_CALIBRATION_PARTICIPANTS}"
                )
        self.model_identity_ = getattr(model, "identity_", None)
        return self

    def notes(self) -> list[str]:
        """One line for the calibration data's tasks the fit left out (the model was not trained on them), and one per
        dimension that left calibration participants out of its boundary and quartiles."""
        self._check_fitted()
        lines = []
        untrained = getattr(self, "untrained_tasks_", [])
        if untrained:
            lines.append(
                f"coach: task(s) {', '.join(untrained)} of the calibration data left out: the model was not trained "
                "on them (a fit leaves the practice tasks out)"
            )
        for d, people in getattr(self, "left_out_", {}).items():
            if people:
                names = ", ".join(list(people)[:5]) + (f" and {len(people) - 5} more" if len(people) > 5 else "")
                reason = next(iter(people.values()))
                lines.append(
                    f"coach: {len(people)} calibration participant(s) left out of the {d} boundary and quartiles, "
                    f"having no {d} measure ({names}; e.g. {reason})"
                )
        return lines

    def _check_fitted(self):
        if not hasattr(self, "axes_"):
            raise ModelError("this Coach is not fitted yet; call fit(model, calibration) or Coach.load(path)")

    def epsilon(self, w) -> dict[str, float]:
        """Dimension -> signed distance of embedding ``w`` to that boundary."""
        self._check_fitted()
        w = np.asarray(getattr(w, "w", w), float).reshape(-1)
        if w.shape != self.perfect_embedding_.shape:
            raise ModelError(f"embedding has {w.size} values; the coach's space has {self.perfect_embedding_.size}")
        if not np.isfinite(w).all():
            raise ModelError(f"embedding {w.tolist()} is not finite (NaN or inf); give finite numbers")
        return {d: check_finite(self.axes_.epsilon(w, d), f"epsilon along {d!r}") for d in DIMENSIONS}

    def advisor(self, condition: str = "cooperative", dimensions: str = "over_under") -> QuartileAdvisor:
        """A :class:`QuartileAdvisor` for ``condition`` with the quartiles of the calibration participants."""
        self._check_fitted()
        calibration = {d: np.array(list(v.values())) for d, v in self.calibration_epsilon_.items()}
        return QuartileAdvisor(condition, dimensions).fit(calibration)

    def advise(
        self,
        w,
        previous_w=None,
        condition: str = "cooperative",
        dimensions: str = "over_under",
        uninformative=(),
    ) -> Advice:
        """Table I feedback for embedding ``w`` (and last round's, for "That is better but...").

        ``uninformative``: dimensions along which the person's own labels carry no information (their style
        measure is NaN: labels that never move show no timing); the robot says so instead of advising them.
        """
        previous = None if previous_w is None else self.epsilon(previous_w)
        epsilon = {d: None if d in uninformative else e for d, e in self.epsilon(w).items()}
        return self.advisor(condition, dimensions).advise(epsilon, previous)

    def advise_participants(
        self, model, dataset, participants=None, condition: str = "cooperative", dimensions: str = "over_under"
    ) -> list[dict]:
        """What ``mindmeld-lfd coach`` prints: one row per participant of ``dataset`` (embedded from their own
        tasks), keys ``participant``, ``epsilon_over_under``, ``quartile``, ``direction``, ``message``,
        ``epsilon_delay``, ``delay_quartile``, ``delay_direction`` and ``note``.

        A person whose DTW style measure along a dimension is NaN (labels that never move show no timing) gets
        None for that dimension's epsilon, quartile and direction, ``note`` says why (the style measure's
        note; None when both are measured), and the message says that nothing can be told along it yet.
        """
        from mindmeld_lfd.style.participants import measure_dataset

        self._check_fitted()
        people = list(dataset.participants if participants is None else participants)
        measures = measure_dataset(dataset.subset(participants=people))
        values = {d: style_values(measures, d) for d in DIMENSIONS}
        notes = measures.attrs.get("notes", {})
        rows = []
        for person in people:
            w = model.embed(dataset.subset(participants=[person])).w
            unknown = tuple(d for d in DIMENSIONS if not np.isfinite(values[d].get(person, np.nan)))
            advice = self.advise(w, condition=condition, dimensions=dimensions, uninformative=unknown)
            both = self.advise(w, condition=condition, dimensions="both", uninformative=unknown).dimensions
            over, delay = both["over_under"], both["delay"]
            rows.append(
                {
                    "participant": person,
                    "epsilon_over_under": None if over.quartile is None else over.epsilon,
                    "quartile": over.quartile,
                    "direction": over.direction,
                    "message": advice.message,
                    "epsilon_delay": None if delay.quartile is None else delay.epsilon,
                    "delay_quartile": delay.quartile,
                    "delay_direction": delay.direction,
                    "note": notes.get(person) if unknown else None,
                }
            )
        return rows
