"""report.md says whose data it is: the figures' footer line (``participant_kinds.figure_footer``) is the first line
under the report's title, in report.html too, and ``data`` in summary.json and ``report --json``, so a reader of the
Markdown alone can tell simulated teachers from people and from bots."""

from __future__ import annotations

import json
import warnings

import pytest
from synthetic_store import reciprocal_tables, write_calibration_study, write_study

from mindmeld_lfd.analysis import reciprocal_report
from mindmeld_lfd.cli import main

SIMULATED_7 = "Data from a study of 7 simulated teachers (synthetic; mindmeld-lfd simulate)"


def _report(folder, capsys, *options):
    """``report FOLDER --json``: (the JSON it printed, report.md's lines, report.html)."""
    out = folder / "report"
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["report", str(folder), "--out", str(out), "--json", *options]) == 0
    printed = json.loads(capsys.readouterr().out)
    return printed, (out / "report.md").read_text().splitlines(), (out / "report.html").read_text()


def _assert_says(printed: dict, lines: list[str], html: str, data: str) -> None:
    (summary,) = printed.values()
    assert summary["data"] == data
    assert lines[:3] == [lines[0], "", data] and lines[0].startswith("# ")  # the first line under the title
    assert sum(line == data for line in lines) == 1 and lines[4].startswith(("## ", "> **Warning:**"))
    assert f"</h1>\n<p class='data'>{data}</p>" in html


@pytest.mark.parametrize(
    "bots, people_study, data",
    [
        ((), False, SIMULATED_7),
        ((), True, "Data from a study of 7 people"),
        (("p03", "p05"), True, "Data from a study of 5 people + 2 bots, pooled (bots: mindmeld-lfd bot)"),
        (tuple(f"p{i:02d}" for i in range(7)), True,
         "Data from bots only: a study of 7 bots (mindmeld-lfd bot): not evidence about people"),
    ],
)  # fmt: skip
def test_the_mindmeld_report_says_whose_data_under_its_title(tmp_path, capsys, bots, people_study, data):
    """3 calibration + 4 test participants: simulated, people, people and bots pooled, bots only."""
    write_study(tmp_path / "study.db", n_test=4, iterations=2, tasks=1, bots=bots, people_study=people_study).close()
    _assert_says(*_report(tmp_path, capsys), data)


def test_participants_people_says_the_people_and_the_bots_left_out(tmp_path, capsys):
    write_study(tmp_path / "study.db", n_test=4, iterations=2, tasks=1, bots=("p03", "p05"), people_study=True).close()
    printed, lines, html = _report(tmp_path, capsys, "--participants", "people")
    _assert_says(printed, lines, html, "Data from a study of 5 people (2 bots left out)")


def test_the_calibration_report_says_whose_data_under_its_title(tmp_path, capsys):
    write_calibration_study(tmp_path / "study.db", study="calibration")
    _assert_says(*_report(tmp_path, capsys), "Data from a study of 2 people + 1 bot, pooled (bots: mindmeld-lfd bot)")


def test_the_reciprocal_report_says_whose_data_under_its_title(tmp_path):
    """A simulated Reciprocal study (no link events) of 6 synthetic teachers, one round each."""
    names = [f"p{i:03d}" for i in range(1, 7)]
    conditions = ("cooperative", "adversarial", "no_feedback")
    events = [(p, "reciprocal_round", json.dumps({"round": 1, "epsilon_over_under": 0.1 * i,
                                                   "dtw_over_under": 0.1, "true_log_gain": None}))
              for i, p in enumerate(names)]  # fmt: skip
    tables = reciprocal_tables({"participant": names, "condition_order": [conditions[i % 3] for i in range(6)],
                                "synthetic": [True] * 6}, events, rounds=1)  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = reciprocal_report.write_reciprocal_report(tables, tmp_path)
    data = SIMULATED_7.replace("7", "6")
    lines = (tmp_path / "report.md").read_text().splitlines()
    _assert_says(summary, lines, (tmp_path / "report.html").read_text(), data)
    assert json.loads((tmp_path / "summary.json").read_text())["reciprocal_study"]["data"] == data
