"""A people study's report: demographics are reported (not errors), data without differences is not tested,
the report keeps its config beside it, and Cronbach's alpha has no item count under ``df``."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import warnings

import numpy as np
import pandas as pd
import pytest
from synthetic_store import STUDY, write_study

from mindmeld_lfd.analysis.questionnaires import demographics, instruments, scored_items
from mindmeld_lfd.analysis.repeated import NoVariation, repeated_measures
from mindmeld_lfd.analysis.report import ONE_ITERATION, write_report
from mindmeld_lfd.analysis.report_config import REPORT_CONFIG, report_config
from mindmeld_lfd.analysis.study import from_store
from mindmeld_lfd.cli import main
from mindmeld_lfd.store import SurveyResponse

# the test participants' answers to the study app's demographics form (study/surveys.py: age 18-99, a gender)
AGES = {"p01": 23, "p02": 31, "p03": 27, "p04": 45}
GENDERS = {"p01": "female", "p02": "male", "p03": "female", "p04": "non-binary"}


def _demographics_rows() -> list[SurveyResponse]:
    rows = []
    for participant, age in AGES.items():
        rows += [
            SurveyResponse(participant, "demographics", "age", age),
            SurveyResponse(participant, "demographics", "gender", GENDERS[participant]),
        ]
    return rows


@pytest.fixture(scope="module")
def people_report(tmp_path_factory):
    """A study with survey answers, each test participant's demographics and one answer to an unknown
    instrument, reported with ``--questionnaires`` (a lab file): ``(out, summary, stdout, stderr, lab file)``."""
    folder = tmp_path_factory.mktemp("people")
    extra = {}
    for row in _demographics_rows():
        extra.setdefault(row.participant, []).append(row)
    extra["p01"].append(SurveyResponse("p01", "lab_form", "q1", 3))  # a real problem: stays a box
    store = write_study(folder / "study.db", seed=1, n_test=4, n_calibration=1, iterations=2, tasks=1, surveys=True,
                        extra_surveys=extra)  # fmt: skip
    store.close()
    lab = folder / "lab.json"
    lab.write_text(
        json.dumps({"format": "mindmeld-lfd questionnaires 1", "instruments": {"fluency": instruments()["fluency"]}})
    )
    out = folder / "out"
    import contextlib
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        warnings.simplefilter("ignore")
        status = main(["report", str(folder), "--out", str(out), "--questionnaires", str(lab)])
    assert status == 0, stderr.getvalue()
    summary = json.loads((out / "summary.json").read_text())["mindmeld_study"]
    return out, summary, stdout.getvalue(), stderr.getvalue(), lab


def test_demographics_are_no_instrument_and_are_summarised():
    surveys = pd.DataFrame(
        [(r.participant, r.instrument, r.item, str(r.response), float(r.response) if r.item == "age" else np.nan)
         for r in _demographics_rows()],
        columns=["participant", "instrument", "item", "response", "value"],
    )  # fmt: skip
    items, problems = scored_items(surveys)
    assert items.empty and problems == []  # was: "unknown instrument 'demographics'" twice per participant
    found = demographics(surveys)
    ages = np.array(list(AGES.values()), dtype=float)
    assert found == {
        "n": 4,
        "age": {"n": 4, "mean": 31.5, "sd": pytest.approx(ages.std(ddof=1), abs=1e-12), "min": 23.0, "max": 45.0},
        "gender": {"female": 2, "male": 1, "non-binary": 1},
    }
    assert ages.std(ddof=1) == pytest.approx(9.574271, abs=1e-6)


def test_the_report_gives_demographics_and_lists_every_box_once(people_report):
    out, summary, _, stderr, _ = people_report
    markdown = (out / "report.md").read_text()
    assert (
        "demographics" not in " ".join(summary["could_not_run"]) and "unknown instrument 'demographics'" not in markdown
    )
    study = markdown.split("## Study\n", 1)[1].split("\n## ", 1)[0]
    assert "| participants who answered | 4 |" in study
    assert "| age, M (SD), n = 4 | 31.5 (9.57) |" in study and "| age, range | 23-45 |" in study
    assert (
        "| gender: female | 2 |" in study and "| gender: male | 1 |" in study and "| gender: non-binary | 1 |" in study
    )
    assert summary["demographics"]["gender"] == {"female": 2, "male": 1, "non-binary": 1}
    assert summary["demographics"]["age"]["mean"] == 31.5
    # a box that is a real problem (an unknown instrument) is in the last list and the stderr count too: one list
    boxes = re.findall(r"^> \*\*Could not run:\*\* (.*)$", markdown, flags=re.M)
    assert "unknown instrument 'lab_form' (participant p01)" in boxes
    listed = summary["could_not_run"]
    assert all(box in listed for box in boxes), [b for b in boxes if b not in listed]
    section = markdown.split("## What could not run\n", 1)[1]
    assert [line[2:] for line in section.splitlines() if line.startswith("- ")] == listed
    assert f"{len(listed)} part(s) of the analysis could not run" in stderr


def test_report_config_is_saved_beside_the_report(people_report):
    from mindmeld_lfd.provenance import software_versions

    out, _, stdout, _, lab = people_report
    config = json.loads((out / REPORT_CONFIG).read_text())
    assert str(out / REPORT_CONFIG) in stdout
    assert config["format"] == "mindmeld-lfd report config 1"
    assert config["options"] == {
        "dir": str(lab.parent.resolve()),
        "store": str(lab.parent.resolve() / "study.db"),
        "out": str(out.resolve()),
        "study": None,
        "questionnaires": str(lab),
        "json": False,
        "participants": "all",
    }
    assert config["study"] == STUDY and config["kind"] == "mindmeld"
    assert config["questionnaires"]["sha256"] == hashlib.sha256(lab.read_bytes()).hexdigest()
    assert config["questionnaires"]["file"] == str(lab.resolve())
    assert config["software"] == software_versions() and config["software"]["mindmeld-lfd"]
    assert config["command"].endswith(f"--questionnaires {lab}")
    # without --questionnaires: the package's item file, with its hash
    default = report_config(study_dir=lab.parent, out=out, study=None, chosen=STUDY, kind="mindmeld")
    assert default["questionnaires"]["file"] is None and len(default["questionnaires"]["sha256"]) == 64
    assert default["questionnaires"]["sha256"] != config["questionnaires"]["sha256"]


def test_cronbach_alpha_rows_have_no_item_count_under_df(people_report):
    out, summary, _, _, _ = people_report
    alpha = [t for t in summary["tests"] if t["test"] == "Cronbach alpha" and t["statistic"] is not None]
    assert alpha and all(t["df"] is None for t in alpha)
    trust = next(t for t in alpha if t["groups"] == "jian_trust/trust")
    assert trust["note"].startswith("12 items")
    row = next(line for line in (out / "report.md").read_text().splitlines()
               if line.startswith("| Cronbach alpha | jian_trust/trust |"))  # fmt: skip
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells[3] == "" and cells[-1].startswith("12 items")  # df empty; the count is the note's


def _long(values: dict, within: str = "condition") -> pd.DataFrame:
    return pd.DataFrame(
        [(f"s{i}", level, v) for level, column in values.items() for i, v in enumerate(column)],
        columns=["subject", within, "dv"],
    )


def test_identical_values_are_not_tested_and_say_so():
    same = [2.5, 3.0, 7.25, 1.0, 4.0]
    with pytest.raises(NoVariation, match=r"no variation between conditions: identical values \(each of the 5"):
        repeated_measures(_long({"a": same, "b": same, "c": same}), "dv", "condition", "subject", ["a", "b", "c"])
    # float rounding is no variation either: a tolerance relative to the data's scale
    noisy = [v * (1 + 1e-15) for v in same]
    with pytest.raises(NoVariation):
        repeated_measures(_long({"a": same, "b": noisy, "c": same}), "dv", "condition", "subject", ["a", "b", "c"])


def test_a_mean_difference_of_float_noise_is_zero_and_an_identical_pair_is_not_tested():
    x = [1.1, 1.9, 1.6, 0.0, 0.4]  # differences .1, .9, .6, -1, -.6 from y: their mean is 0, in floats 2.2e-17
    y = [1.0, 1.0, 1.0, 1.0, 1.0]
    assert 0 < abs(np.mean(np.array(x) - np.array(y))) < 1e-16
    frame = repeated_measures(_long({"a": x, "b": y, "c": y}, "level"), "dv", "level", "subject", ["a", "b", "c"])
    t = frame[(frame["test"] == "paired t (post hoc)") & (frame["groups"] == "a vs b")].iloc[0]
    assert (t["statistic"], t["p"], t["effect_size"], (t["ci_low"] + t["ci_high"]) / 2) == (0.0, 1.0, 0.0, 0.0)
    assert t["note"].startswith("mean difference 0 (SE")
    same = frame[(frame["test"] == "paired t (post hoc)") & (frame["groups"] == "b vs c")].iloc[0]
    assert np.isnan(same["statistic"]) and np.isnan(same["p"])
    assert same["note"] == "mean difference 0; could not run: no variation between b and c: identical values"
    # the levels differ within participants, so the omnibus tests run (pingouin's, as before)
    anova = frame[frame["test"] == "repeated-measures ANOVA"].iloc[0]
    assert np.isfinite(anova["statistic"]) and np.isfinite(anova["p"]) and anova["n"] == 5


@pytest.mark.slow
def test_a_one_iteration_study_with_identical_distances_prints_no_noise(tmp_path):
    store = write_study(tmp_path / "study.db", seed=4, n_test=5, n_calibration=1, iterations=1, tasks=1)
    tables = from_store(store)
    store.close()
    trials = tables.trials.copy()
    # every condition evaluates the shared initial policy: each participant's distance is the same in all three
    base = {p: 3.0 + 0.1 * i for i, p in enumerate(sorted(trials["participant"].unique()))}
    trials["final_distance"] = trials["participant"].map(base) * (1 + 1e-16 * (trials["condition"] == "bc"))
    trials["goal_reached"] = False
    tables = dataclasses.replace(tables, trials=trials)
    assert tables.config["iterations"] == 1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = write_report(tables, tmp_path / "out")["mindmeld_study"]
    markdown = (tmp_path / "out" / "report.md").read_text()
    listed = summary["could_not_run"]
    distance = next(m for m in listed if m.startswith("repeated-measures ANOVA of final distance: "))
    assert distance == (
        "repeated-measures ANOVA of final distance: the repeated-measures comparison of final distance: no variation "
        "between conditions: identical values (each of the 5 participants has the same final_distance under "
        f"mindmeld, dagger, bc) ({ONE_ITERATION})"
    )
    assert any(m.startswith("ordering effects (condition position): ") and "no variation between positions" in m
               for m in listed)  # fmt: skip
    assert f"> **Could not run:** {distance}" in markdown
    assert not [t for t in summary["tests"] if t["section"] == "distance"]  # no F = -6.7e-15, no Mauchly chi2 = inf
    row = next(line for line in markdown.splitlines() if line.startswith("| distance |"))
    assert row.count("no variation between conditions: identical values") == 3 and "p = |" not in row
    assert "e-1" not in markdown.split("## Paper vs this run", 1)[0].split("## Table I", 1)[1]
