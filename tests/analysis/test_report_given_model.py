"""A study app's MIND MELD study given its model (``serve --meld-model DIR``): its calibration group has no training
embeddings or corrections, and the report says so once, in H1's section and in ``could_not_run``; a study app's study
that fitted its own model and a simulated study do not get the line."""

from __future__ import annotations

import json
import warnings

import pytest
from synthetic_store import write_study

from mindmeld_lfd.analysis.given_model import given_meld_model
from mindmeld_lfd.cli import main
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.web.protocol_inputs import StudyOptions
from mindmeld_lfd.web.study_records import people_files

IDENTITY = {"config.json": "a" * 64, "weights.pt": "b" * 64}
LINE = "The MIND MELD model was given to the study app (`serve --meld-model {}`): it was trained on other people"


def _report(folder, out) -> tuple[dict, str, str]:
    """``report --json`` of ``folder``: (its summary.json's study, report.md, report.html)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["report", str(folder), "--out", str(out), "--json"]) == 0
    summary = json.loads((out / "summary.json").read_text())["mindmeld_study"]
    return summary, (out / "report.md").read_text(), (out / "report.html").read_text()


def _study(folder, config: dict, **options):
    write_study(folder / "study.db", n_test=5, iterations=2, tasks=1, config=config, **options).close()
    return folder


@pytest.fixture(scope="module")
def given(tmp_path_factory):
    """The study app's stored config of a study given ``--meld-model`` (its own writer, ``people_files``), the
    calibration group without training embeddings or corrections, as the app leaves it; and its report."""
    folder = tmp_path_factory.mktemp("given")
    model = folder / "elsewhere" / "model"
    config = people_files(StudyOptions(meld_model=str(model)), None, IDENTITY)
    _study(folder, config, people_study=True, calibration_derivations=False)
    return str(model.resolve()), _report(folder, folder / "report")


def test_a_given_model_s_report_says_why_h1_and_h2_have_no_calibration_group(given):
    path, (summary, markdown, html) = given
    line = LINE.format(path)
    # once in the report's sections (H1's, above H2), and in the list of what could not run with the same text
    sections = markdown.split("\n## ")
    h1 = next(s for s in sections if s.startswith("H1: MIND MELD's label improvement"))
    assert f"> **Could not run:** {line}" in h1
    assert "H1's calibration row and H2's calibration points need them." in h1
    assert [s.split("\n", 1)[0] for s in sections if line in s] == ["H1: MIND MELD's label improvement",
                                                                    "What could not run"]  # fmt: skip
    assert markdown.count(line) == 2 and html.count(line) == 2
    assert html.count(f"<p class='skip'><b>Could not run:</b> {line}") == 1
    assert [m for m in summary["could_not_run"] if "was given to the study app" in m] == [
        f"{line}, so this study's calibration group has no training embeddings or corrections; H1's calibration row "
        "and H2's calibration points need them."
    ]
    # what it explains: H1 has only its test row, H2 only the test participants' embeddings
    h1_rows = [t for t in summary["tests"] if t["section"] == "h1"]
    assert [t["groups"] for t in h1_rows] == ["test"]
    assert {t["n"] for t in summary["tests"] if t["section"] == "h2"} == {5}


@pytest.mark.parametrize("kind", ["fitted by the study app", "simulated"])
def test_a_study_whose_model_was_fitted_on_its_calibration_group_gets_no_line(kind, tmp_path):
    if kind == "simulated":  # simulate mindmeld-study's config: no meld_model key at all
        config, options = StudyConfig(calibration_participants=3, test_participants=5, iterations=2).to_dict(), {}
    else:  # the study app without --meld-model: meld_model None
        config, options = people_files(StudyOptions(), None, None), {"people_study": True}
    assert given_meld_model(config) is None
    summary, markdown, html = _report(_study(tmp_path, config, **options), tmp_path / "report")
    for text in (markdown, html, *summary["could_not_run"]):
        assert "was given to the study app" not in text
    assert sorted(t["groups"] for t in summary["tests"] if t["section"] == "h1") == ["calibration", "test"]
    assert {t["n"] for t in summary["tests"] if t["section"] == "h2"} == {8}


def test_only_a_stored_folder_counts_as_given():
    assert given_meld_model({"meld_model": "/lab/model", "model_identity": IDENTITY}) == "/lab/model"
    for config in ({}, {"meld_model": None}, {"meld_model": ""}, {"meld_model": 3}, None):
        assert given_meld_model(config) is None
