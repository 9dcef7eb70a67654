"""An interim MIND MELD study report names who is not complete (the store's status) and says what its analyses do
with them; the names are cut to the first few and "and N more". (The Reciprocal and calibration reports' lines:
test_reciprocal_report.py, test_calibration_report.py.)"""

from __future__ import annotations

import json
import warnings

import pandas as pd
from synthetic_store import STUDY, _trial, write_study

from mindmeld_lfd.analysis.participant_status import names, not_complete
from mindmeld_lfd.analysis.report import write_report
from mindmeld_lfd.analysis.study import from_store
from mindmeld_lfd.store import ParticipantRecord


def test_names_are_cut_to_the_first_five_and_n_more():
    assert names([]) == "" and names(["p1"]) == "p1" and names(["p1", "p2", "p3"]) == "p1, p2 and p3"
    assert names([f"p{i}" for i in range(1, 6)]) == "p1, p2, p3, p4 and p5"
    assert names([f"p{i}" for i in range(1, 9)]) == "p1, p2, p3, p4, p5 and 3 more"


def test_not_complete_reads_the_store_s_status_and_nothing_else():
    frame = pd.DataFrame({"participant": ["a", "b", "c"], "status": ["complete", "in_progress", "pending"]})
    assert not_complete(frame) == {"b": "in_progress", "c": "pending"}
    assert not_complete(frame, among=["a", "c"]) == {"c": "pending"}
    assert not_complete(frame.drop(columns="status")) == {}  # nothing known: nobody named


def test_an_interim_mindmeld_report_names_who_is_not_complete(tmp_path):
    """b01 is part-way through bc, b02 has not begun: both counted and named; b01's evaluation is in the
    per-condition counts and left out of the RM ANOVA (no dagger or mindmeld yet), as the line says."""
    with write_study(tmp_path / "study.db", n_test=4, iterations=2, tasks=1, people_study=True) as store:
        order = ("bc", "dagger", "mindmeld")
        store.add_participants(STUDY, [ParticipantRecord(b, "test", order) for b in ("b01", "b02")])
        store.begin_participant(STUDY, "b01")
        store.record_trial(STUDY, _trial("b01", "evaluation", "bc", 1, "test"))
        tables = from_store(store)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = write_report(tables, tmp_path / "report")["mindmeld_study"]
    study = (tmp_path / "report" / "report.md").read_text().split("## Study\n", 1)[1].split("\n## ", 1)[0]
    assert (
        "9 participants (3 calibration, 6 test), 25 evaluations. 2 of the 9 are not complete (in progress: b01; "
        "pending: b02): a test participant's conditions count with what they have recorded so far: one they are "
        "part-way through with the iterations evaluated so far (Kaplan-Meier censors it at the last one), one they "
        "have not reached leaves them out of the within-subjects tests (RM ANOVA, ordering effects, Table I: named "
        "in the test's note); a calibration-group participant has no training embedding or corrections until "
        "complete, so is in no H1 calibration row and no H2 point."
    ) in study
    assert summary["not_complete"] == {"b01": "in_progress", "b02": "pending"}
    assert summary["conditions"]["bc"]["participants"] == 5 and summary["conditions"]["dagger"]["participants"] == 4
    rm_anova = next(t for t in summary["tests"] if t["section"] == "distance")
    assert rm_anova["n"] == 4 and "b01" in json.dumps(summary["tests"])
