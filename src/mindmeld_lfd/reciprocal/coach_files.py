"""Coach files: a fitted :class:`~mindmeld_lfd.reciprocal.coach.Coach` as one JSON file (``coach.json``, beside
the model by ``mindmeld-lfd train --semantic``) and its tie to the model it was fitted on.

A coach belongs to one model: ``coach.json`` records the model's identity (the SHA-256 of its
``config.json`` and ``weights.pt``, :func:`~mindmeld_lfd.meld.model_files.model_identity`), and
:meth:`CoachFile.load` refuses a coach file beside (or given with) another model -- a retrained model
in the same folder, a file copied from elsewhere. A file written before the identity was kept
is accepted with a warning on stderr (refusing would break every older model folder).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.reciprocal.boundaries import DIMENSIONS, SemanticAxes, StyleBoundary

if TYPE_CHECKING:
    from mindmeld_lfd.reciprocal.coach import Coach

COACH_FILE = "coach.json"
_KIND = "mindmeld-lfd reciprocal coach"


class CoachFile:
    """The file half of :class:`~mindmeld_lfd.reciprocal.coach.Coach` (its base class): the fitted coach as a
    dict and as JSON (:meth:`to_dict`, :meth:`from_dict`, :meth:`save`, :meth:`read`), and the check that a coach
    read back belongs to a given model (:meth:`load`, :meth:`check_model`)."""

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
