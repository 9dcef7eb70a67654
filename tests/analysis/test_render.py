"""The report's blocks and JSON records: whole counts as integers, and one list of what could not run."""

from __future__ import annotations

import json

from mindmeld_lfd.analysis import render
from mindmeld_lfd.analysis.render import Section, to_markdown
from mindmeld_lfd.analysis.report_run import ReportRun
from mindmeld_lfd.analysis.results import result_frame, result_row
from mindmeld_lfd.errors import AnalysisError


def test_whole_df_and_n_are_integers_and_a_welch_df_stays_a_float():
    frame = result_frame(
        [
            result_row("paired t", "a vs b", 1.5, 2.0, 0.27, n=3.0),
            result_row("Welch t", "a vs b", 2.1, 7.45, 0.07, n=10),
            result_row("F", "a vs b vs c", 4.0, 2, 0.05, df2=10.0, n=6),
            result_row("log-rank", "a vs b", n=4, note="events 0 vs 0; could not run: no events"),
        ]
    )
    records = render.test_records("section", frame)
    assert [(r["df"], r["df2"], r["n"]) for r in records] == [
        (2, None, 3),
        (7.45, None, 10),
        (2, 10, 6),
        (None, None, 4),
    ]
    text = json.dumps(records)
    assert '"df": 2, "df2": null, "p": 0.27' in text and '"n": 3,' in text and '"df": 7.45' in text
    assert records[3]["note"] == "events 0 vs 0; could not run: no events"  # the JSON says why p is null


def test_every_row_that_could_not_run_and_every_refusal_is_listed_once(tmp_path):
    run = ReportRun(tmp_path, "mindmeld-lfd report")
    s = run.section("tests")
    frame = result_frame(
        [
            result_row("log-rank, goal reached 1x", "mindmeld vs dagger", 3.9, 1, 0.05, n=4, note="events 2 vs 0"),
            result_row("log-rank, goal reached 2x", "mindmeld vs dagger", n=4, note="events 0 vs 0; could not run: no events"),
            result_row("H1 label improvement", "test", n=1, note="could not run: the paired t test needs at least 2 participants"),
        ]
    )  # fmt: skip
    run.record(s, "logrank", frame)

    def refuse():
        raise AnalysisError("the reason")

    assert run.attempt(s, "Poisson regression of goal counts", refuse) is None
    assert run.skipped == [
        "log-rank, goal reached 2x: mindmeld vs dagger: no events (events 0 vs 0)",
        "H1 label improvement: test: the paired t test needs at least 2 participants",
        "Poisson regression of goal counts: the reason",
    ]
    assert isinstance(run.failures["Poisson regression of goal counts"], AnalysisError)


def test_a_star_in_a_caption_does_not_end_its_italics(tmp_path):
    section = Section("Fig. 2")
    section.figure(tmp_path / "fig2.png", "negative = closer to w*, the opposite sign")
    assert "*negative = closer to w\\*, the opposite sign*" in to_markdown("t", [section])


def test_an_infinite_statistic_is_printed_not_a_crash():
    """An F with no variance within the groups is infinite: the report prints it (JSON: null)."""
    assert [render.number(float(v)) for v in ("inf", "-inf", "nan")] == ["inf", "-inf", ""]
    assert render.json_number(float("inf")) is None
