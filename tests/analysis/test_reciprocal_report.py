"""The Reciprocal report on hand-made people: which sign of delta epsilon means closer to w*, in words and on Fig. 2's
axis, a refusal that counts people in plain text, the pooled-SD row of Table II ('-' below 2 values) and an interim
report's line on who is not complete."""

from __future__ import annotations

import json
import math
import warnings

import pandas as pd
import pytest
from synthetic_store import reciprocal_tables

from mindmeld_lfd.analysis import reciprocal_report
from mindmeld_lfd.analysis.reciprocal import delta_epsilon, one_way_anova_tukey, rounds_frame, table_two
from mindmeld_lfd.analysis.study import StudyTables
from mindmeld_lfd.errors import AnalysisError

# |eps| round 1 -> 2: the cooperative person moves 0.26 closer to w*, the adversarial one 0.12 away
EPSILON = {"r1": ("cooperative", 0.50, -0.24), "r2": ("adversarial", 0.30, 0.42), "r3": ("no_feedback", -0.40, 0.10)}


def _tables(epsilon=EPSILON, status=None) -> StudyTables:
    """``epsilon``: participant -> (condition, eps round 1, eps round 2; None: no such round stored); ``status``:
    participant -> the store's status (a ``status`` column; participants with no round given there too)."""
    events = [
        (p, "reciprocal_round", json.dumps({"round": k, "epsilon_over_under": eps, "dtw_over_under": 0.1 * k,
                                            "true_log_gain": 0.0}))
        for p, (_, first, last) in epsilon.items()
        for k, eps in ((1, first), (2, last))
        if eps is not None
    ]  # fmt: skip
    participants = {"participant": list(epsilon), "condition_order": [c for c, _, _ in epsilon.values()]}
    if status is not None:
        participants["status"] = [status[p] for p in epsilon]
    return reciprocal_tables(participants, events)


def _write(tables, out) -> tuple[dict, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = reciprocal_report.write_reciprocal_report(tables, out)["reciprocal_study"]
    return summary, (out / "report.md").read_text()


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    labels = []
    original = reciprocal_report.change_figure

    def spy(changes, path, ylabel, title, footer=None):
        labels.append((title, ylabel))
        return original(changes, path, ylabel, title, footer)

    reciprocal_report.change_figure = spy
    try:
        out = tmp_path_factory.mktemp("reciprocal")
        summary = reciprocal_report.write_reciprocal_report(_tables(), out)["reciprocal_study"]
    finally:
        reciprocal_report.change_figure = original
    return out, summary, labels


def test_the_report_says_which_sign_of_delta_epsilon_is_closer_to_w_star(written):
    out, summary, labels = written
    assert summary["delta_epsilon"]["cooperative"] == pytest.approx(0.26)  # |0.50| - |-0.24|: closer to w*
    assert summary["delta_epsilon"]["adversarial"] == pytest.approx(-0.12)
    markdown = (out / "report.md").read_text()
    sign = (
        "delta eps = |eps_1| - |eps_last| (round 1 minus the last round): positive = the person's embedding ended "
        "closer to w* (the perfect demonstrator's), negative = farther from it."
    )
    assert markdown.count(sign) == 2  # beside the ANOVA and beside Table II
    assert "## Fig. 2: |epsilon_i| - |epsilon_1| per round" in markdown
    assert "negative = closer to w\\*, the opposite sign of Table II's delta eps" in markdown
    # Fig. 2 plots |eps_i| - |eps_1| (-0.26 for the cooperative person) and its axis says so
    assert ("Fig. 2", "|eps_over_under|(i) - |eps_over_under|(1)\n(< 0: closer to w*)") in labels
    assert ("Fig. 3", "|dtw_over_under|(i) - |dtw_over_under|(1)\n(< 0: closer to optimal)") in labels


def test_too_few_people_for_the_anova_are_counted_in_words(written):
    _, summary, _ = written
    message = next(m for m in summary["could_not_run"] if m.startswith("ANOVA of delta eps_over_under"))
    assert message.endswith(  # MIN_SUBJECTS per condition, as the repeated-measures ANOVA
        "needs at least 4 participants with both rounds in every condition; cooperative has 1 (1 cooperative, "
        "1 adversarial, 1 none)"
    )
    rounds = pd.DataFrame({"participant": ["a", "a", "b", "b"], "condition": ["cooperative"] * 2 + ["none"] * 2,
                           "round": [1, 2, 1, 2], "epsilon_over_under": [0.5, 0.2, 0.3, 0.3]})  # fmt: skip
    with pytest.raises(AnalysisError, match=r"; cooperative has 1 \(1 cooperative, 1 none\)$"):
        one_way_anova_tukey(delta_epsilon(rounds), "delta_epsilon", "delta eps_over_under")
    with pytest.raises(AnalysisError, match=r"needs at least 2 conditions; got 2 cooperative$"):
        one_way_anova_tukey(delta_epsilon(rounds.assign(condition="cooperative")), "delta_epsilon", "d")


STANDARDIZED_ROW = "| delta eps_over_under / pooled SD |"


def _standardized_row(markdown: str) -> list[str]:
    line = next(line for line in markdown.splitlines() if line.startswith(STANDARDIZED_ROW))
    return [cell.strip() for cell in line.split("|")[2:-1]]


def test_the_pooled_sd_row_is_blank_when_no_condition_has_two_values(written):
    """One person per condition: no spread to pool, so no number in pooled SDs (and null in the JSON)."""
    out, summary, _ = written
    assert summary["delta_epsilon_standardized_by_dimension"]["over_under"] == dict.fromkeys(
        ("cooperative", "adversarial", "none")
    )
    assert _standardized_row((out / "report.md").read_text()) == ["-", "-", "-", "-"]


# delta eps = |eps_1| - |eps_2|: Cooperative 0.3, 0.1, 0.2; Adversarial -0.1, -0.3; None one person, 0.05
UNEVEN = {"c1": ("cooperative", 0.5, 0.2), "c2": ("cooperative", 0.4, 0.3), "c3": ("cooperative", -0.6, 0.4),
          "a1": ("adversarial", 0.3, -0.4), "a2": ("adversarial", 0.2, 0.5), "n1": ("no_feedback", 0.25, -0.2)}  # fmt: skip


def test_the_pooled_sd_row_is_blank_for_a_condition_of_one_and_pools_the_others(tmp_path):
    """It showed None's single value over the other conditions' SD while its mean (SD) cell was '-'."""
    summary, markdown = _write(_tables(UNEVEN), tmp_path)
    # by hand: means 0.2 and -0.2; variances 0.01 (2 df) and 0.02 (1 df): pooled SD sqrt(0.04 / 3)
    pooled = math.sqrt((2 * 0.01 + 1 * 0.02) / 3)
    standardized = summary["delta_epsilon_standardized_by_dimension"]["over_under"]
    assert standardized["cooperative"] == pytest.approx(0.2 / pooled, rel=1e-9)  # sqrt(3)
    assert standardized["adversarial"] == pytest.approx(-0.2 / pooled, rel=1e-9)
    assert standardized["none"] is None
    assert _standardized_row(markdown) == ["1.73", "-1.73", "-", "-"]
    # the ANOVA needs 4 values in every condition: it did not run, and the mean (SD) row is '-' for None too
    assert any(m.startswith("ANOVA of delta eps_over_under") for m in summary["could_not_run"])
    tables = _tables(UNEVEN)
    _, rows = table_two(rounds_frame(tables.participants, tables.events, tables.embeddings))
    assert rows[0][3] == "-" and rows[1][1:] == ["1.73", "-1.73", "-", "-"]


def test_an_interim_report_names_who_is_not_complete_and_what_each_analysis_does_with_them(tmp_path):
    """It counted 6 participants, 3 of them in progress, without a word of it."""
    epsilon = {**EPSILON, "r4": ("cooperative", 0.6, 0.1), "r5": ("adversarial", 0.2, None),
               "r6": ("no_feedback", None, None)}  # fmt: skip
    status = {"r1": "complete", "r2": "complete", "r3": "complete", "r4": "in_progress", "r5": "in_progress",
              "r6": "pending"}  # fmt: skip
    summary, markdown = _write(_tables(epsilon, status), tmp_path)
    assert "Study 'reciprocal-study' (seed 0): 5 participants (2 Cooperative, 2 Adversarial, 1 None)" in markdown
    assert (
        "2 of the 5 are not complete (in progress: r4 and r5): their rounds so far are in Figs. 2 and 3; the tests "
        "of round 1 vs round 2 (RM ANOVA, delta eps and its ANOVA, DTW Friedman, Table II) take a participant with "
        "both rounds, so they leave out r5 (not both rounds yet) and include r4 (has both); the subjective rows take "
        "complete answer sets only. 1 more enrolled participant, r6 (pending), has no round stored yet and is in no "
        "analysis."
    ) in markdown
    assert summary["not_complete"] == {"r4": "in_progress", "r5": "in_progress", "r6": "pending"}
    # what the line says: r4 is in delta eps (Cooperative's mean over r1's 0.26 and r4's 0.5), r5 is not
    assert summary["delta_epsilon"]["cooperative"] == pytest.approx((0.26 + 0.5) / 2)
    assert summary["delta_epsilon"]["adversarial"] == pytest.approx(-0.12)


def test_a_complete_study_s_report_has_no_line_on_unfinished_participants(tmp_path):
    summary, markdown = _write(_tables(status=dict.fromkeys(EPSILON, "complete")), tmp_path)
    assert "not complete" not in markdown and summary["not_complete"] == {}
