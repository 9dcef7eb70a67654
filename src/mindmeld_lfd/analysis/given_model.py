"""Whether a study app's MIND MELD study was given its MIND MELD model (``serve --meld-model DIR``), and what that
leaves out of H1 and H2.

The study app records, in the study's stored config, ``meld_model``: the folder it was given (absolute), or None
when it fitted MIND MELD itself on the study's complete calibration-group participants
(``web.study_records.people_files``; ``docs/study_app.md``, *What a people study stores as its config*). Only a
fitted model records the learned (``training``) embeddings of the calibration participants it was trained on and
MIND MELD's corrections of their calibration labels; a given model was trained on other people, so this study's
calibration group gets neither (``web.protocols.StudyProtocol._load_or_fit``). H1's calibration row and H2's
calibration points read exactly those, so the report says why they are missing (:func:`given_model_note`).

A simulated study (``simulate mindmeld-study``) always fits its own model, and its config has no ``meld_model`` key;
neither has a people study stored before the app recorded it, which therefore cannot tell and gets no line.
"""

from __future__ import annotations

GIVEN_MODEL_KEY = "meld_model"
"""The stored config's key of ``serve --meld-model`` (the web layer's ``people_files``; analysis sits above the web
layer and does not import it)."""


def given_meld_model(config) -> str | None:
    """The ``--meld-model`` folder a study's stored ``config`` records as given to the study app; None where MIND
    MELD was fitted on the study's calibration group (a None there) or the config does not say (no such key)."""
    value = config.get(GIVEN_MODEL_KEY) if isinstance(config, dict) else None
    return value if isinstance(value, str) and value else None


def given_model_note(tables) -> str | None:
    """The report's one line on a study whose MIND MELD model was given (:func:`given_meld_model` of its config):
    why H1's calibration row and H2's calibration points are missing; None for any other study."""
    path = given_meld_model(tables.config)
    if path is None:
        return None
    return (
        f"The MIND MELD model was given to the study app (`serve --meld-model {path}`): it was trained on other "
        "people, so this study's calibration group has no training embeddings or corrections; H1's calibration row "
        "and H2's calibration points need them."
    )
