"""A Reciprocal MIND MELD study's rounds as the store holds them, and as one table.

The store has no table of its own for a round: each round a participant finished is one event of kind
:data:`ROUND_EVENT` (its payload: ``round``, ``epsilon`` per dimension and its amortised twin, the quartiles, the
message the robot gave, the DTW measures, a synthetic person's true style; written by
``study.reciprocal_runner.round_events``, for simulated people and for people in the study app alike) and its
re-estimated embedding ``w`` is an embedding with source ``round i``. Events are the study's history and survive a
participant's reset, so the rounds of a run that was redone (or reset and not begun again) are still there: a
participant's current rounds are the round events after its last ``begin`` or ``reset`` event.

:func:`rounds_table` flattens them into one row per participant and round of each participant's current run;
``analysis.reciprocal.rounds_frame`` (the report's rounds) adds the paper's condition name to it, and
``export_study`` writes it as ``rounds.parquet``.
"""

from __future__ import annotations

import json
import numbers

import pandas as pd

ROUND_EVENT = "reciprocal_round"
"""The kind of the event that holds one round of a Reciprocal MIND MELD participant."""
RUN_STARTS = ("begin", "reset")
"""The events after which a participant's earlier rounds are no longer its current run's."""
TEXT_FIELDS = ("participant", "message")
"""The columns of :func:`rounds_table` that hold text (every other payload field is a number or null)."""
EMPTY_COLUMNS = ("participant", "round", "w")
"""The columns of :func:`rounds_table` when no round is stored: the payload's fields come from the events."""


def current_round_events(events: pd.DataFrame) -> pd.DataFrame:
    """The :data:`ROUND_EVENT` rows of ``events`` (``store.events``: per participant in time order) of each
    participant's current run: those before its last ``begin`` belong to a run that was redone, those before its
    last ``reset`` to a run whose data was deleted (a participant reset and not begun again has none)."""
    keep = []
    for _, part in events.groupby("participant", sort=False):
        starts = [i for i, kind in enumerate(part["kind"]) if kind in RUN_STARTS]
        tail = part.iloc[starts[-1] + 1 :] if starts else part
        keep.append(tail[tail["kind"] == ROUND_EVENT])
    return pd.concat(keep) if keep else events.iloc[:0]


def rounds_table(events: pd.DataFrame, embeddings: pd.DataFrame) -> pd.DataFrame:
    """One row per participant and round of each participant's current run (:func:`current_round_events`), sorted
    by participant and round: ``participant``, ``round`` (int), the other fields of the event's payload (a field
    whose values are all numbers or null is a number column, null = NaN; ``message`` stays text, null where the
    robot said nothing) and ``w``, that round's embedding (source ``round i``) as a list of floats, None when it is
    not stored. A field holding anything else (text beside numbers, a list) is text, each value as JSON, so the table
    is always Parquet-writable; an event with no whole-number ``round`` is no row (``events.parquet`` keeps it). No
    round events: an empty table with the columns :data:`EMPTY_COLUMNS`."""
    rows = []
    for row in current_round_events(events).itertuples(index=False):
        payload = json.loads(row.payload) if isinstance(row.payload, str) else dict(row.payload)
        rows.append({"participant": row.participant, **payload})
    if not rows:
        return pd.DataFrame({"participant": pd.Series(dtype=object), "round": pd.Series(dtype="int64"),
                             "w": pd.Series(dtype=object)})  # fmt: skip
    frame = pd.DataFrame(rows)
    if "round" not in frame:
        frame["round"] = float("nan")
    for column in frame.columns:
        values = frame[column].dropna()
        if column not in TEXT_FIELDS and all(_is_number(v) for v in values):
            frame[column] = pd.to_numeric(frame[column], errors="coerce")
        elif column != "participant" and not all(isinstance(v, str) for v in values):  # a written table never fails
            frame[column] = frame[column].map(_as_text)
    frame["round"] = pd.to_numeric(frame["round"], errors="coerce")
    frame = frame[frame["round"].notna() & (frame["round"] % 1 == 0)]  # an event without a round number: not a row
    frame["round"] = frame["round"].astype(int)
    vectors = {
        (r.participant, int(r.source.split()[1])): list(r.vector)
        for r in embeddings.itertuples(index=False)
        if r.source.startswith("round ") and r.source.split()[1].isdigit() and len(r.source.split()) == 2
    }
    frame["w"] = [vectors.get((p, r)) for p, r in zip(frame["participant"], frame["round"], strict=True)]
    first = ["participant", "round"]
    frame = frame[first + [c for c in frame.columns if c not in first]]
    return frame.sort_values(first).reset_index(drop=True)


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _as_text(value):
    """A payload value of a text column: text as it is, null (None or NaN, a field the event lacks) as None, anything
    else as its JSON."""
    if value is None or isinstance(value, str) or (isinstance(value, float) and value != value):
        return None if not isinstance(value, str) else value
    return json.dumps(value)
