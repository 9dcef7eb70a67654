"""The coach's calibration participants: enough of them for the quartiles (:func:`check_calibration_size`), and
each one's embedding (:func:`calibration_embeddings`).

The calibration data are the model's training data: a participant counts as a training
participant only when their name **and** their data match (:mod:`mindmeld_lfd.meld.identity`).
"""

from __future__ import annotations

import numpy as np

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.reciprocal.feedback import MIN_CALIBRATION_PARTICIPANTS


def check_calibration_size(participants, source: str, remedy: str = "") -> None:
    """A :class:`ConfigError` unless ``participants`` holds at least :data:`MIN_CALIBRATION_PARTICIPANTS`
    (``remedy``: what else the user could do, appended to the message)."""
    n = len(participants)
    if n < MIN_CALIBRATION_PARTICIPANTS:
        raise ConfigError(
            f"{source}: only {n} participant(s); the coach (the quartiles of Table I) needs the calibration data "
            f"of at least {MIN_CALIBRATION_PARTICIPANTS} participants{remedy}"
        )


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
