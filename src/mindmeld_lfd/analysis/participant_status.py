"""Who is not complete yet: an interim report's participants line names them and says what each analysis does with them.

A report run while a study is still running reads every participant the store holds, whatever its status
(``participants.status``: ``pending``, ``in_progress`` or ``complete``, docs/store.md; the store's own notion of
complete, set when the participant's last step is written). No analysis filters on it: each takes what a participant
has recorded so far, as far as its own rule allows. The reports' participants lines therefore say how many of the
participants they count are not complete, name them (:func:`names`, the first few and "and N more") and say where
they are included and where left out (:func:`mindmeld_text`, :func:`reciprocal_text`, :func:`calibration_text`).
"""

from __future__ import annotations

import pandas as pd

from mindmeld_lfd.store.records import PARTICIPANT_STATUSES

SHOWN = 5
"""How many names a line gives before "and N more"."""
COMPLETE = PARTICIPANT_STATUSES[-1]
"""The store's status of a participant whose every step is written (``complete``)."""


def names(participants, shown: int = SHOWN) -> str:
    """``a, b and c``; past ``shown`` names, the first ``shown`` and "and N more"."""
    participants = list(participants)
    if len(participants) > shown:
        return f"{', '.join(participants[:shown])} and {len(participants) - shown} more"
    if len(participants) > 1:
        return f"{', '.join(participants[:-1])} and {participants[-1]}"
    return "".join(participants)


def not_complete(participants: pd.DataFrame, among=None) -> dict[str, str]:
    """participant -> status of those not complete (sorted by name), of ``among`` when given; empty when the frame
    has no ``status`` column (nothing is known)."""
    if "status" not in participants.columns:
        return {}
    rows = participants[participants["status"] != COMPLETE]
    if among is not None:
        rows = rows[rows["participant"].isin(set(among))]
    return dict(sorted(zip(rows["participant"], rows["status"].astype(str), strict=True)))


def _who(unfinished: dict[str, str], total: int) -> str:
    """The count and names of ``unfinished`` of ``total``: 2 of the 6 are not complete (in progress: p04, p05; ...)."""
    by_status = {}
    for participant, status in unfinished.items():
        by_status.setdefault(status.replace("_", " "), []).append(participant)
    listed = "; ".join(f"{status}: {names(people)}" for status, people in sorted(by_status.items()))
    verb = "is" if len(unfinished) == 1 else "are"
    return f"{len(unfinished)} of the {total} {verb} not complete ({listed})"


MINDMELD_TREATMENT = (
    "a test participant's conditions count with what they have recorded so far: one they are part-way through with "
    "the iterations evaluated so far (Kaplan-Meier censors it at the last one), one they have not reached leaves "
    "them out of the within-subjects tests (RM ANOVA, ordering effects, Table I: named in the test's note); a "
    "calibration-group participant has no training embedding or corrections until complete, so is in no H1 "
    "calibration row and no H2 point"
)
"""What the MIND MELD study report does with a participant not complete."""
CALIBRATION_TREATMENT = (
    "they are measured on the tasks they recorded (data quality, styles); `study dataset` leaves them out unless "
    "given --all-participants"
)
"""What the calibration study report does with a participant not complete."""


def status_text(participants: pd.DataFrame, treatment: str) -> str | None:
    """A report's sentence on its participants not complete and what it does with them, ``treatment``
    (:data:`MINDMELD_TREATMENT`, :data:`CALIBRATION_TREATMENT`); None when every one is complete."""
    unfinished = not_complete(participants)
    return f"{_who(unfinished, len(participants))}: {treatment}." if unfinished else None


def mindmeld_text(participants: pd.DataFrame) -> str | None:
    """The MIND MELD study report's sentence on its participants not complete (None: every one is)."""
    return status_text(participants, MINDMELD_TREATMENT)


def calibration_text(participants: pd.DataFrame) -> str | None:
    """The calibration study report's sentence on its participants not complete (None: every one is)."""
    return status_text(participants, CALIBRATION_TREATMENT)


def reciprocal_text(participants: pd.DataFrame, rounds: pd.DataFrame) -> str | None:
    """The Reciprocal study report's sentence on the participants of ``rounds`` (one row per participant and round
    stored) not complete, and on those enrolled with no round stored yet (None: nobody is either).

    The per-round figures take every round stored; the tests of round 1 against the last round (the RM ANOVA, delta
    epsilon and its ANOVA, the DTW Friedman, Table II) take a participant with both rounds, complete or not
    (``reciprocal.first_and_last``); the subjective rows take complete answer sets only."""
    counted = sorted(set(rounds["participant"]))
    unfinished = not_complete(participants, counted)
    never = not_complete(participants.loc[~participants["participant"].isin(counted)])
    parts = []
    if unfinished:
        last = int(rounds["round"].max())
        stored = {p: set(r) for p, r in rounds.groupby("participant")["round"]}
        out = [p for p in unfinished if not {1, last} <= stored[p]]
        tested = [p for p in unfinished if {1, last} <= stored[p]]
        text = (
            f"{_who(unfinished, len(counted))}: their rounds so far are in Figs. 2 and 3; the tests of round 1 vs "
            f"round {last} (RM ANOVA, delta eps and its ANOVA, DTW Friedman, Table II) take a participant with both "
            "rounds, so they"
        )
        if out:
            text += f" leave out {names(out)} (not both rounds yet)" + (" and" if tested else "")
        if tested:
            text += f" include {names(tested)} ({'has' if len(tested) == 1 else 'have'} both)"
        parts.append(text + "; the subjective rows take complete answer sets only.")
    if never:
        listed = names(f"{p} ({status.replace('_', ' ')})" for p, status in never.items())
        one = len(never) == 1
        parts.append(
            f"{len(never)} more enrolled participant{'' if one else 's'}, {listed}, {'has' if one else 'have'} no "
            f"round stored yet and {'is' if one else 'are'} in no analysis."
        )
    return " ".join(parts) or None
