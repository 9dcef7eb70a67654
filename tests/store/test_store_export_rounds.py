"""A Reciprocal study's per-round results in the export (``rounds.parquet``): the rows the report's rounds frame has,
each participant's current run only; a MIND MELD study's export has no such file."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from store_fixtures import study_record

from mindmeld_lfd.analysis.reciprocal import rounds_frame
from mindmeld_lfd.analysis.study import from_export
from mindmeld_lfd.errors import AnalysisError
from mindmeld_lfd.store import ParticipantRecord, StudyRecord, StudyStore, export_study
from mindmeld_lfd.store.rounds import EMPTY_COLUMNS, ROUND_EVENT, rounds_table
from mindmeld_lfd.study.reciprocal_runner import PAYLOAD_FIELDS, round_embeddings, round_events

STUDY = "reciprocal-study"
PEOPLE = {"r001": "cooperative", "r002": "adversarial", "r003": "no_feedback"}
MESSAGE = "You are turning too much. Turn less."


def _rounds(name: str, condition: str, rounds: int, shift: float) -> pd.DataFrame:
    """A participant's rounds frame as ``run_rounds`` gives it: every value a function of (name, round, shift)."""
    base = int(name[1:]) + shift
    rows = []
    for k in range(1, rounds + 1):
        last = k == rounds
        rows.append(
            {
                "participant": name,
                "condition": condition,
                "round": k,
                "epsilon_over_under": base / 10 - k / 7,
                "epsilon_delay": -base / 9 + k / 11,
                "amortized_epsilon_over_under": base / 10 - k / 7 + 1 / 3,
                "amortized_epsilon_delay": -base / 9 + k / 11 - 1 / 3,
                "w": (base + k / 3, -k / 7, 2 / 3),
                "amortized_w": (base + k / 3 + 0.5, -k / 7, 2 / 3),
                "quartile_over_under": k % 4 + 1,
                "quartile_delay": None if last else (k + 1) % 4 + 1,
                "message": None if last or condition == "none" else f"{MESSAGE} ({name}, round {k}, {shift})",
                "true_log_gain": 0.3 - k / 13,
                "true_delay": 0.1 + k / 17,
                "dtw_over_under": float("nan") if k == 2 else base / 5 + k,  # NaN: the runner stores None
                "dtw_delay": 0.05 * k,
            }
        )
    frame = pd.DataFrame(rows)
    frame["quartile_delay"] = pd.Series([r["quartile_delay"] for r in rows], dtype=object)  # None stays None
    return frame


def _record_run(store: StudyStore, name: str, rounds: pd.DataFrame, *, complete: bool = True) -> None:
    _, status = store.participant(STUDY, name)
    store.begin_participant(STUDY, name, reset=status == "in_progress")
    for embedding in round_embeddings(name, rounds):
        store.record_embedding(STUDY, embedding)
    for event in round_events(name, rounds):
        store.record_event(STUDY, event)
    if complete:
        store.mark_complete(STUDY, name)


@pytest.fixture
def reciprocal(tmp_path):
    """r001 and r003 ran once; r002 ran four rounds, was reset and redone with two rounds of other values."""
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(StudyRecord(STUDY, "reciprocal", {"rounds": 2, "dimensions": "over_under"}, seed=3))
        store.add_participants(
            STUDY, [ParticipantRecord(p, "test", (c,), None, synthetic=True) for p, c in PEOPLE.items()]
        )
        store.record_event(STUDY, round_events("r003", _rounds("r003", "none", 1, 50.0))[0])  # before any begin
        _record_run(store, "r001", _rounds("r001", "cooperative", 2, 0.0))
        _record_run(store, "r002", _rounds("r002", "adversarial", 4, 100.0), complete=False)
        store.reset_participant(STUDY, "r002")  # as a redo does: its events stay, the rest is deleted
        _record_run(store, "r002", _rounds("r002", "adversarial", 2, 0.0))
        _record_run(store, "r003", _rounds("r003", "none", 2, 0.0))
        yield store


def test_rounds_parquet_holds_each_participants_last_run_as_the_rounds_frame_does(reciprocal, tmp_path):
    paths = export_study(reciprocal, STUDY, tmp_path / "export")
    exported = pd.read_parquet(paths["rounds"])
    assert exported[["participant", "round"]].values.tolist() == [
        [p, k] for p in ("r001", "r002", "r003") for k in (1, 2)
    ]  # r002's first run (rounds 1-4, shift 100) and r003's event before its begin are left out
    expected = pd.concat([_rounds(p, "x", 2, 0.0) for p in PEOPLE], ignore_index=True)
    expected.loc[expected["participant"] == "r003", "message"] = None  # r003 is in None: the robot said nothing
    for column in ("epsilon_over_under", "epsilon_delay", "amortized_epsilon_over_under", "true_log_gain"):
        np.testing.assert_array_equal(exported[column].to_numpy(), expected[column].to_numpy(), err_msg=column)
    np.testing.assert_array_equal(exported["dtw_over_under"], expected["dtw_over_under"])  # NaN where NaN
    assert exported["quartile_over_under"].tolist() == [2, 3] * 3
    assert np.isnan(exported["quartile_delay"].iloc[1]) and exported["quartile_delay"].iloc[0] == 3
    assert exported["message"].fillna("").tolist() == [  # no message: null (NaN in pandas' text column)
        f"{MESSAGE} (r001, round 1, 0.0)",
        "",
        f"{MESSAGE} (r002, round 1, 0.0)",
        "",
        "",
        "",
    ]
    assert [list(w) for w in exported["w"]] == [list(w) for w in expected["w"]]
    assert set(PAYLOAD_FIELDS) | {"participant", "condition", "w"} == set(exported.columns)
    assert list(exported.columns[:3]) == ["participant", "condition", "round"] and exported["round"].dtype == np.int64
    # the stored condition, beside each round: no join with participants.parquet needed
    assert exported["condition"].tolist() == ["cooperative"] * 2 + ["adversarial"] * 2 + ["no_feedback"] * 2
    exported = exported.drop(columns="condition")

    # the same rows as the report's rounds frame, column by column (its condition aside)
    with reciprocal.snapshot():
        frame = rounds_frame(reciprocal.participants(STUDY), reciprocal.events(STUDY), reciprocal.embeddings(STUDY))
    assert frame["condition"].tolist() == ["cooperative"] * 2 + ["adversarial"] * 2 + ["none"] * 2
    frame = frame.drop(columns="condition")
    assert list(frame.columns) == list(exported.columns)
    pd.testing.assert_frame_equal(exported.drop(columns="w"), frame.drop(columns="w"))
    assert [list(w) for w in exported["w"]] == frame["w"].tolist()

    info = json.loads(paths["study"].read_text())
    assert info["kind"] == "reciprocal" and info["tables"]["rounds"] == {"file": "rounds.parquet", "rows": 6}
    assert len(pd.read_parquet(paths["trials"])) == 0  # trials.parquet is MIND MELD's evaluations: none here
    # the export is still read by the analysis (which takes the rounds from events, as from the store)
    tables = from_export(tmp_path / "export")
    again = rounds_frame(tables.participants, tables.events, tables.embeddings).drop(columns="condition")
    pd.testing.assert_frame_equal(again.drop(columns="w"), exported.drop(columns="w"))


def test_a_reciprocal_study_without_rounds_exports_an_empty_rounds_table(tmp_path):
    with StudyStore.create(tmp_path / "study.db") as store:
        store.add_study(StudyRecord(STUDY, "reciprocal", {"rounds": 4}, seed=0))
        store.add_participants(STUDY, [ParticipantRecord("r001", "test", ("cooperative",))])
        store.begin_participant(STUDY, "r001")
        paths = export_study(store, STUDY, tmp_path / "export")
    rounds = pd.read_parquet(paths["rounds"])
    assert list(rounds.columns) == ["participant", "condition", "round", "w"] and len(rounds) == 0
    assert list(EMPTY_COLUMNS) == ["participant", "round", "w"]
    assert json.loads(paths["study"].read_text())["tables"]["rounds"] == {"file": "rounds.parquet", "rows": 0}


def test_a_mindmeld_export_has_no_rounds_table_not_even_one_left_from_before(reciprocal, tmp_path):
    out = tmp_path / "export"
    assert export_study(reciprocal, STUDY, out)["rounds"].is_file()  # a Reciprocal study exported here first
    with StudyStore.create(tmp_path / "mindmeld.db") as store:
        store.add_study(study_record())
        paths = export_study(store, study_record().name, out)
    assert "rounds" not in paths and not (out / "rounds.parquet").exists()
    assert "rounds" not in json.loads(paths["study"].read_text())["tables"]


def test_rounds_table_keeps_the_events_after_each_participants_last_begin_or_reset(tmp_path):
    def event(participant, kind, payload=None):
        if kind == ROUND_EVENT:
            payload = {**payload, "dtw_delay": None}  # a measure nobody had: a number column all NaN, not nulls
        return {"participant": participant, "kind": kind, "payload": json.dumps(payload or {})}

    events = pd.DataFrame(
        [
            event("b", ROUND_EVENT, {"round": 1, "epsilon_over_under": 9.0, "message": "old"}),  # no begin: kept
            event("a", "begin"),
            event("a", ROUND_EVENT, {"round": 1, "epsilon_over_under": 1.0, "message": "first run"}),
            event("a", ROUND_EVENT, {"round": 2, "epsilon_over_under": 2.0, "message": None}),
            event("a", "reset"),
            event("a", "begin"),
            event("a", ROUND_EVENT, {"round": 1, "epsilon_over_under": -0.25, "message": "redone"}),
            event("a", "pause"),
            event("c", "begin"),
            event("c", ROUND_EVENT, {"round": 1, "epsilon_over_under": 5.0, "message": "deleted run"}),
            event("c", "reset"),  # reset and not begun again: its rounds' data is gone, so are its rounds
        ]
    )
    embeddings = pd.DataFrame(
        {
            "participant": ["a", "a", "b"],
            "source": ["round 1", "round 1 amortized", "calibration"],
            "dimension": [2, 2, 2],
            "vector": [[0.5, -1.5], [9.0, 9.0], [7.0, 7.0]],
        }
    )
    table = rounds_table(events, embeddings)
    assert table["dtw_delay"].dtype == np.float64 and table["dtw_delay"].isna().all()
    table.to_parquet(tmp_path / "rounds.parquet")
    assert pd.read_parquet(tmp_path / "rounds.parquet")["dtw_delay"].dtype == np.float64  # a double column
    assert table.drop(columns="dtw_delay").to_dict("records") == [
        {"participant": "a", "round": 1, "epsilon_over_under": -0.25, "message": "redone", "w": [0.5, -1.5]},
        {"participant": "b", "round": 1, "epsilon_over_under": 9.0, "message": "old", "w": None},
    ]
    assert rounds_table(events[events["kind"] != ROUND_EVENT], embeddings).columns.tolist() == list(EMPTY_COLUMNS)


def test_rounds_table_of_odd_payloads_is_still_written_and_drops_events_without_a_round(tmp_path):
    """Text beside numbers or a list in one field becomes text (JSON per value), so the export never fails on a
    payload; an event with no whole-number round is no row (the event itself stays in events.parquet)."""
    payloads = [
        {"round": 1, "x": 1.5, "note": "hi", "extra": [1, 2]},
        {"round": "2", "x": "odd", "note": 3},
        {"x": 5.0},  # no round
        {"round": 2.5},  # not a whole round
    ]
    events = pd.DataFrame([{"participant": "a", "kind": ROUND_EVENT, "payload": json.dumps(p)} for p in payloads])
    embeddings = pd.DataFrame({"participant": [], "source": [], "dimension": [], "vector": []})
    table = rounds_table(events, embeddings)
    assert table["round"].tolist() == [1, 2] and table["x"].tolist() == ["1.5", "odd"]
    assert (
        table["note"].tolist() == ["hi", "3"] and table["extra"].iloc[0] == "[1, 2]" and pd.isna(table["extra"].iloc[1])
    )
    table.to_parquet(tmp_path / "rounds.parquet")
    assert pd.read_parquet(tmp_path / "rounds.parquet")["x"].tolist() == ["1.5", "odd"]


def test_rounds_frame_says_when_every_stored_round_belongs_to_a_reset_run():
    participants = pd.DataFrame({"participant": ["a"], "condition_order": ["cooperative"]})
    payload = json.dumps({"round": 1, "epsilon_over_under": 1.0})
    events = pd.DataFrame(
        {"participant": ["a"] * 3, "kind": ["begin", ROUND_EVENT, "reset"], "payload": ["{}", payload, "{}"]}
    )
    embeddings = pd.DataFrame({"participant": [], "source": [], "dimension": [], "vector": []})
    with pytest.raises(AnalysisError, match=r"no participant's current run has a round yet \(the study's 1 "):
        rounds_frame(participants, events, embeddings)
