"""The coach: ``w*``, both boundaries and the quartiles, fitted once on a model's calibration participants.

:class:`Coach` ties Sec. III together for one fitted MIND MELD model: the perfect
demonstrator (:mod:`~mindmeld_lfd.reciprocal.perfect`), the boundaries through it
(:mod:`~mindmeld_lfd.reciprocal.boundaries`) and the calibration participants'
``epsilon`` that the quartiles of Table I come from
(:mod:`~mindmeld_lfd.reciprocal.feedback`). It is saved as one JSON file
(``coach.json``, beside the model by ``mindmeld-lfd train --semantic``) so that
advice for a new person needs only the model and that person's labels.

A coach belongs to one model: ``coach.json`` records the model's identity (the SHA-256 of its
``config.json`` and ``weights.pt``, :func:`~mindmeld_lfd.meld.model_files.model_identity`), and
:meth:`Coach.load` refuses a coach file beside (or given with) another model -- a retrained model
in the same folder, a file copied from elsewhere. A file written before the identity was kept
is accepted with a warning on stderr (refusing would break every older model folder).

The calibration data are the model's training data: a participant counts as a training
participant only when their name **and** their data match (:mod:`mindmeld_lfd.meld.identity`).
People whose style measure along a dimension is NaN (labels that never move show no timing)
are left out of that dimension's boundary and quartiles (``left_out_`` says who and why).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.reciprocal.boundaries import (
    DIMENSIONS,
    SemanticAxes,
    StyleBoundary,
    fit_semantic_axes,
    style_values,
)
from mindmeld_lfd.reciprocal.feedback import MIN_CALIBRATION_PARTICIPANTS, Advice, QuartileAdvisor, check_finite
from mindmeld_lfd.reciprocal.perfect import PerfectDemonstrator
from mindmeld_lfd.teachers.population import check_seed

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
    """``Coach(starts, steps, C, seed).fit(model, calibration, styles=None, membership="match")``.

    ``calibration``: the model's training data (see :func:`calibration_embeddings` for ``membership``); under
    ``membership="match"`` its tasks that the model was not trained on (a fit's practice tasks) are left out of
    everything, named in ``untrained_tasks_`` and :meth:`notes`.
    ``styles``: where the over/under and delay categories come from: None = the DTW
    measures of ``calibration`` (:func:`mindmeld_lfd.style.measures.measure_dataset`),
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
            from mindmeld_lfd.style.measures import measure_dataset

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
        from mindmeld_lfd.style.measures import measure_dataset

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

    # ------------------------------------------------------------ files
    def to_dict(self) -> dict:
        self._check_fitted()
        return {
            "kind": _KIND,
            "version": 1,
            "settings": {"starts": self.starts, "steps": self.steps, "C": self.C, "seed": self.seed},
            # the files of the model it was fitted on (model_identity); None: not known when it was written
            "model": getattr(self, "model_identity_", None),
            "perfect_embedding": self.perfect_embedding_.tolist(),
            "predicted_correction": self.predicted_correction_,
            "normals": {d: b.normal_.tolist() for d, b in self.axes_.boundaries.items()},
            "spearman": self.axes_.spearman,
            "signed_spearman": self.axes_.signed_spearman,
            "labels_from": self.labels_from_,
            "calibration_epsilon": self.calibration_epsilon_,
            "left_out": getattr(self, "left_out_", {d: {} for d in DIMENSIONS}),
        }

    @classmethod
    def from_dict(cls, data: dict, source: str = "coach") -> Coach:
        if not isinstance(data, dict) or data.get("kind") != _KIND:
            raise ConfigError(
                f"{source}: not a coach file (no kind {_KIND!r}); `mindmeld-lfd train DATA --out MODEL --semantic` "
                f"writes MODEL/{COACH_FILE} (from Python: Coach.save)"
            )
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
            left_out = data.get("left_out") or {}  # absent in files written before people were left out
            coach.left_out_ = {d: {str(p): str(v) for p, v in (left_out.get(d) or {}).items()} for d in DIMENSIONS}
            identity = data.get("model")  # absent in files written before the model's identity was kept
            coach.model_identity_ = None if identity is None else {str(k): str(v) for k, v in identity.items()}
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ConfigError(f"{source}: coach file is missing or has a bad field ({exc})") from None
        return coach

    def save(self, path) -> Path:
        """Write the coach as JSON to ``path`` (a file, or a model folder: ``coach.json`` in it).

        Written into a model folder (or as its ``coach.json``), the coach records that folder's model identity;
        a coach fitted on another model than the one saved there is refused (a :class:`ModelError`).
        """
        from mindmeld_lfd.meld.model_files import model_identity

        path = coach_file(path)
        beside = _model_folder_of(path)
        if beside is not None:
            identity = model_identity(beside)
            known = getattr(self, "model_identity_", None)
            if known is not None and known != identity:
                raise ModelError(
                    f"{path}: this coach was fitted on another model than the one in {beside} (its "
                    f"{_differing(known, identity)} differs); fit the coach on the model saved there"
                )
            self.model_identity_ = identity
        path.write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")
        return path

    @classmethod
    def load(cls, path, model=None) -> Coach:
        """The coach of ``path``: a model folder (its ``coach.json``) or a coach file.

        It is checked against ``model`` (a model folder, or a loaded :class:`~mindmeld_lfd.meld.MindMeld`), by
        default the model folder the file lies in: a coach fitted on another model is a :class:`ModelError`
        naming both. A coach file that does not say which model it was fitted on is accepted with a warning on
        stderr (:meth:`check_model`).
        """
        coach = cls.read(path)
        coach.check_model(path, _model_folder_of(coach_file(path)) if model is None else model)
        return coach

    @classmethod
    def read(cls, path) -> Coach:
        """The coach written in ``path`` (a model folder's ``coach.json`` or a coach file), not checked against a
        model: :meth:`load` reads and checks it."""
        path = coach_file(path)
        if not path.exists():
            raise ConfigError(
                f"{path}: no coach file; `mindmeld-lfd train DATA --out MODEL --semantic` writes one beside the model "
                f"(MODEL/{COACH_FILE})"
            )
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}: not valid JSON ({exc})") from None
        return cls.from_dict(data, str(path))

    def check_model(self, path, model) -> None:
        """A :class:`ModelError` unless this coach (read from ``path``) was fitted on ``model`` (a model folder or
        a loaded MindMeld; None: nothing to check).

        A coach that does not say which model it was fitted on (written by an earlier mindmeld-lfd, or fitted on a
        model not saved yet and written outside a model folder) cannot be checked: it is accepted with one warning
        line on stderr.
        """
        from mindmeld_lfd.meld.model_files import WEIGHTS_FILE, model_identity

        if model is None:
            return
        path = coach_file(path)
        if isinstance(model, str | Path):
            folder, identity = Path(model), model_identity(model)
            what = str(folder / WEIGHTS_FILE)
            beside = _model_folder_of(path)
            if beside is not None and beside.resolve() == folder.resolve():
                remedy = (
                    f"retrain with `mindmeld-lfd train DATA --out {folder} --semantic`, or remove {path} and fit "
                    f"the coach from the model's training data (`mindmeld-lfd coach {folder} DATA --calibration "
                    f"TRAINING_DATA`)"
                )
            else:  # a coach file kept elsewhere than the model folder
                remedy = (
                    f"give the coach of this model ({folder / COACH_FILE}, written by `mindmeld-lfd train DATA "
                    f"--out {folder} --semantic`)"
                )
        else:
            identity = getattr(model, "identity_", None)
            if identity is None:
                return  # a model never saved or loaded: no files to compare with
            folder = what = "the model given"
            remedy = "fit the coach on this model (Coach().fit(model, training_data)) or give the coach of this model"
        known = getattr(self, "model_identity_", None)
        if known is None:
            print(
                f"mindmeld-lfd: warning: {path} does not say which model it was fitted on (written by an earlier "
                f"mindmeld-lfd, or fitted before the model was saved); it is used as the coach of {folder}: make "
                f"sure it is that model's (train with --semantic again to write one that says)",
                file=sys.stderr,
            )
            return
        if known != identity:
            raise ModelError(
                f"{path} is the coach of another model than {what} (the model's {_differing(known, identity)} "
                f"differs from the one the coach was fitted on: retrained, or the coach file copied from elsewhere); "
                f"{remedy}"
            )


def coach_file(path) -> Path:
    """The coach file ``path`` names: ``path`` itself, or :data:`COACH_FILE` in it when it is a folder."""
    path = Path(path)
    return path / COACH_FILE if path.is_dir() else path


def _model_folder_of(path: Path) -> Path | None:
    """The model folder a coach file named :data:`COACH_FILE` lies in, or None."""
    from mindmeld_lfd.meld.model_files import CONFIG_FILE, WEIGHTS_FILE

    folder = path.parent
    if path.name == COACH_FILE and (folder / CONFIG_FILE).is_file() and (folder / WEIGHTS_FILE).is_file():
        return folder
    return None


def _differing(known: dict, identity: dict) -> str:
    names = [name for name in sorted(set(known) | set(identity)) if known.get(name) != identity.get(name)]
    return " and ".join(names) or "identity"


def calibration_embeddings(model, calibration, membership: str = "match") -> dict[str, np.ndarray]:
    """The embedding of each participant of ``calibration``.

    The calibration data are the model's training data: by default (``membership='match'``, the rule of
    :mod:`mindmeld_lfd.meld.identity`) every participant must be a training participant whose name **and**
    data match, and gets their training embedding; anyone else is a :class:`ModelError`.
    ``membership='new'`` embeds every participant from their calibration tasks (:meth:`MindMeld.embed`; for
    other people than the training ones), ``'in-sample'`` takes the training embedding of every training name
    whatever the data.
    """
    from mindmeld_lfd.meld.identity import in_sample_participants

    remedy = (
        "the coach is fitted on the model's own training data: give the dataset the model was trained on "
        "(library: Coach.fit(..., membership='new') embeds other people from their tasks)"
    )
    try:
        in_sample = in_sample_participants(
            getattr(model, "fingerprints_", None), model.participants_, calibration, membership
        )
    except ModelError as exc:
        reason = str(exc).split("; pass --new")[0]  # identity's hint names evaluate's options, not the coach's
        raise ModelError(f"{reason}; {remedy}") from None
    others = [p for p in calibration.participants if p not in in_sample]
    if membership == "match" and others:
        raise ModelError(
            f"{calibration.source}: participant {others[0]!r}"
            f"{f' and {len(others) - 1} more' if len(others) > 1 else ''} not among the model's "
            f"{len(model.participants_)} training participants; {remedy}"
        )
    trained = model.embeddings_
    out = {}
    for person in calibration.participants:
        if person in in_sample:
            out[person] = trained[person]
        else:
            out[person] = model.embed(calibration.subset(participants=[person])).w
    return out
