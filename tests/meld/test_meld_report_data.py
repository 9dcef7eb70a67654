"""meld.md (``meld.report.write_meld_report``: the demo's MIND MELD section) says whose data it is under its heading:
the line its figures carry (``participant_kinds.simulated_footer``)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.analysis.participant_kinds import simulated_footer
from mindmeld_lfd.meld.evaluate import Evaluation
from mindmeld_lfd.meld.report import MeldReport, report_markdown, write_meld_report


def _report() -> MeldReport:
    """Three training teachers and nobody held out: what the Markdown and the figure read, no model fitted."""
    people = pd.DataFrame({"participant": ["a", "b", "c"], "in_sample": True, "improvement_mae": [0.5, 0.6, 0.4]})
    evaluation = Evaluation(0.5, 0.7, people, {})
    empty = pd.DataFrame(columns=["style", "spearman", "spearman_p", "pearson", "n"])
    training = {"a": np.array([0.0, 1.0]), "b": np.array([1.0, 0.0]), "c": np.array([0.5, 0.5])}
    return MeldReport(evaluation, evaluation, None, empty, empty, empty, float("nan"), {}, training)


@pytest.mark.filterwarnings("ignore:No data for colormapping")
def test_meld_md_says_whose_data_under_its_heading(tmp_path):
    data = simulated_footer(3)
    paths = write_meld_report(_report(), tmp_path, footer=data)
    lines = paths["markdown"].read_text().splitlines()
    assert lines[:4] == ["## MIND MELD label correction", "", data, ""] and lines.count(data) == 1
    assert data == "Data: 3 simulated teachers (synthetic; mindmeld-lfd simulate)"
    assert "| in-sample (learned embedding) | 3 | 50.0% | 70.0% |" in lines


def test_without_a_footer_the_section_starts_with_its_table():
    """The demo's report.md (its own "Everything below is simulated" line) and the benchmarks embed the section."""
    lines = report_markdown(_report(), None).splitlines()
    assert lines[:3] == [
        "## MIND MELD label correction",
        "",
        "| participants | n | MAE improvement | MSE improvement |",
    ]
