"""The Reciprocal report on three hand-made people: which sign of delta epsilon means closer to w*, in words
and on Fig. 2's axis, and a refusal that counts people in plain text."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from synthetic_store import reciprocal_tables

from mindmeld_lfd.analysis import reciprocal_report
from mindmeld_lfd.analysis.reciprocal import delta_epsilon, one_way_anova_tukey
from mindmeld_lfd.analysis.study import StudyTables
from mindmeld_lfd.errors import AnalysisError

# |eps| round 1 -> 2: the cooperative person moves 0.26 closer to w*, the adversarial one 0.12 away
EPSILON = {"r1": ("cooperative", 0.50, -0.24), "r2": ("adversarial", 0.30, 0.42), "r3": ("no_feedback", -0.40, 0.10)}


def _tables() -> StudyTables:
    events = [
        (p, "reciprocal_round", json.dumps({"round": k, "epsilon_over_under": eps, "dtw_over_under": 0.1 * k,
                                            "true_log_gain": 0.0}))
        for p, (_, first, last) in EPSILON.items()
        for k, eps in ((1, first), (2, last))
    ]  # fmt: skip
    participants = {"participant": list(EPSILON), "condition_order": [c for c, _, _ in EPSILON.values()]}
    return reciprocal_tables(participants, events)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    labels = []
    original = reciprocal_report.change_figure

    def spy(changes, path, ylabel, title):
        labels.append((title, ylabel))
        return original(changes, path, ylabel, title)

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
    assert message.endswith(
        "needs at least 2 conditions with 2 participants each; got 1 cooperative, 1 adversarial, 1 none"
    )
    rounds = pd.DataFrame({"participant": ["a", "a", "b", "b"], "condition": ["cooperative"] * 2 + ["none"] * 2,
                           "round": [1, 2, 1, 2], "epsilon_over_under": [0.5, 0.2, 0.3, 0.3]})  # fmt: skip
    with pytest.raises(AnalysisError, match=r"; got 1 cooperative, 1 none$"):
        one_way_anova_tukey(delta_epsilon(rounds), "delta_epsilon", "delta eps_over_under")
