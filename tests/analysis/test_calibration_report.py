"""A calibration study's report (``serve --protocol mindmeld-calibration``): each person's DTW style, data quality
and one line for the MIND MELD study's analyses; and its path to a trained model (``study dataset`` -> ``train``)."""

from __future__ import annotations

import base64
import json
from datetime import UTC, datetime, timedelta

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.analysis.calibration_report import NOT_APPLICABLE, STYLE_HEADERS
from mindmeld_lfd.analysis.render import number
from mindmeld_lfd.analysis.report import write_report
from mindmeld_lfd.analysis.study import from_store
from mindmeld_lfd.cli import main
from mindmeld_lfd.store import EventRecord, ParticipantRecord, StudyRecord, StudyStore, TickSeries, TrialRecord
from mindmeld_lfd.study.calibration import PROTOCOL
from mindmeld_lfd.style.participants import measure_dataset
from mindmeld_lfd.tasks.dataset import from_frame, read_dataset

STUDY = "mindmeld-calibration"
PRACTICE = ("task_01", "task_02")
TASKS = ("task_03", "task_04", "task_05")
START = datetime(2026, 1, 1, tzinfo=UTC)
PEOPLE = {  # name: (gain, delay s, tasks labelled, status); p04 leaves the wheel straight on task_04
    "p01": (1.6, 0.3, PRACTICE + TASKS, "complete"),
    "p02": (0.6, -0.2, PRACTICE + TASKS, "complete"),
    "p03": (1.0, 0.1, PRACTICE + TASKS[:2], "in_progress"),
    "p04": (1.2, 0.0, PRACTICE + TASKS, "complete"),
    "p05": (1.0, 0.0, (), "pending"),
}


def _ticks(rng, task: int, gain: float, delay: float, still: bool, n: int = 80, dt: float = 0.1) -> TickSeries:
    time = np.arange(n) * dt
    optimal = 250 * np.sin(time * (1.1 + 0.2 * task)) + 60 * np.sin(time * 3.1)
    label = np.zeros(n) if still else np.clip(gain * np.interp(time - delay, time, optimal) + rng.normal(0, 5, n),
                                               -540, 540)  # fmt: skip
    zeros = np.zeros(n)
    return TickSeries(time, zeros, zeros, zeros, zeros, label, label=label, optimal=optimal)


def write_calibration_study(
    path, protocol: str | None = PROTOCOL, bots: tuple[str, ...] = (), people_study: bool = False
) -> StudyStore:
    """A calibration-protocol study as the study app stores it (config as ``calibration.study_record``'s);
    ``bots``: the participants stored as bots (``mindmeld-lfd bot``); ``people_study``: each participant gets the
    ``participant_link`` event the study app logs when it gives out a link (same random draws)."""
    rng = np.random.default_rng(7)
    store = StudyStore.create(path)
    config = {"task_seed": 0, "tasks": [*PRACTICE, *TASKS], "practice_tasks": list(PRACTICE), "steps": [80] * 5}
    store.add_study(StudyRecord(STUDY, "mindmeld", {"protocol": protocol, **config} if protocol else config, 0))
    store.add_participants(STUDY, [ParticipantRecord(p, "calibration", (), synthetic=p in bots) for p in PEOPLE])
    for name in PEOPLE if people_study else ():
        store.record_event(STUDY, EventRecord(name, "participant_link", START, {"token_sha256": "0"}))
    for name, (gain, delay, tasks, status) in PEOPLE.items():
        if not tasks:
            continue
        store.begin_participant(STUDY, name)
        for i, task in enumerate(tasks):
            ticks = _ticks(rng, i, gain, delay, still=(name == "p04" and task == "task_04"))
            store.record_trial(STUDY, TrialRecord(name, "calibration", "none", 0, task, False, False, 1.0, 80, 8.0,
                                                  START, START + timedelta(seconds=8), ticks))  # fmt: skip
        if status == "complete":
            store.mark_complete(STUDY, name)
    return store


@pytest.fixture(scope="module")
def calibration_report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("calibration_study")
    with write_calibration_study(folder / "study.db") as store:
        tables = from_store(store)
        ticks = store.ticks(STUDY, kind="calibration")
    out = folder / "report"
    summary = write_report(tables, out, command="mindmeld-lfd report test")
    return folder, out, summary, ticks


def _expected_styles(ticks: pd.DataFrame) -> pd.DataFrame:
    """style/'s measures of the people's calibration tasks (practice dropped), built here from the store's ticks."""
    scored = ticks[~ticks["task"].isin(PRACTICE)]
    frame = pd.DataFrame({"participant": scored["participant"], "task": scored["task"], "step": scored["tick"],
                          "time": scored["time"], "label_0": scored["label"], "truth_0": scored["optimal"]})  # fmt: skip
    return measure_dataset(from_frame(frame, "expected")).set_index("participant")


def test_a_calibration_study_gets_its_own_report_without_could_not_run_boxes(calibration_report):
    _, out, summary, _ = calibration_report
    assert list(summary) == ["calibration_study"]
    report = summary["calibration_study"]
    assert report["could_not_run"] == []
    text = (out / "report.md").read_text()
    assert text.count("Could not run") == 0
    assert text.count(NOT_APPLICABLE) == 1 and report["mindmeld_study_analyses"] == NOT_APPLICABLE
    assert [line[3:] for line in text.splitlines() if line.startswith("## ")] == [
        "Calibration study",
        "Data quality",
        "Each person's style (DTW over/under-correction and delay)",
        "The MIND MELD study's analyses",
    ]
    assert report["participants"] == {"total": 5, "pending": 1, "in_progress": 1, "complete": 3}
    assert "5 participants (3 complete, 1 in_progress, 1 pending), 11 calibration trials and 8 practice trials" in text


def test_the_participants_line_names_who_is_not_complete_and_what_the_report_does_with_them(calibration_report):
    _, out, summary, _ = calibration_report
    study = (out / "report.md").read_text().split("## Calibration study\n", 1)[1].split("\n## ", 1)[0]
    assert (
        "5 participants (3 complete, 1 in_progress, 1 pending), 11 calibration trials and 8 practice trials. 2 of the "
        "5 are not complete (in progress: p03; pending: p05): they are measured on the tasks they recorded (data "
        "quality, styles); `study dataset` leaves them out unless given --all-participants."
    ) in study
    # as said: p03's two tasks are measured, p05 is listed with nothing
    styles = {row["participant"]: row["tasks"] for row in summary["calibration_study"]["styles"]}
    assert styles["p03"] == 2 and styles["p05"] == 0


def test_an_all_bot_calibration_study_s_report_says_it_is_no_evidence_about_people(tmp_path):
    """Bots only: the warning box at the top (no word of Reciprocal feedback); people, or no study app: none."""
    for name, options in (("bots", {"bots": tuple(PEOPLE), "people_study": True}), ("people", {"people_study": True}),
                          ("no-links", {"bots": tuple(PEOPLE)})):  # fmt: skip
        with write_calibration_study(tmp_path / name / "study.db", **options) as store:
            tables = from_store(store)
        write_report(tables, tmp_path / name / "report")
    markdown = (tmp_path / "bots" / "report" / "report.md").read_text()
    box = (
        "> **Warning:** Every participant analysed here is a bot: 5 bots (synthetic teachers of `mindmeld-lfd bot`), "
        "so this report is a dry run of the pipeline, not a study of people. Bots answer every questionnaire"
    )
    assert box in markdown and markdown.index(box) < markdown.index("## Calibration study")
    assert "Reciprocal" not in markdown
    for name in ("people", "no-links"):
        assert "> **Warning:**" not in (tmp_path / name / "report" / "report.md").read_text(), name


def test_the_style_table_holds_style_measures_of_each_person(calibration_report):
    _, out, summary, ticks = calibration_report
    expected = _expected_styles(ticks)
    styles = pd.DataFrame(summary["calibration_study"]["styles"]).set_index("participant")
    assert list(styles.index) == ["p01", "p02", "p03", "p04", "p05"]
    # p05 recorded nothing: listed with its reason, not left out unsaid
    assert styles.loc["p05", "tasks"] == 0 and styles.loc["p05", "note"] == "no calibration task recorded yet"
    assert styles.loc["p05", ["over_under", "gain", "delay"]].isna().all()
    styles = styles.drop(index="p05")
    np.testing.assert_allclose(styles["over_under"], expected["over_under"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(styles["delay"], expected["delay"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(styles["gain"], np.exp(expected["over_under"]), rtol=1e-12, atol=1e-14)
    assert styles["tasks"].tolist() == expected["tasks"].tolist() == [3, 3, 2, 3]  # p04's still task: gain at the floor
    # the measures find the people's styles: over-correcting and late, under-correcting and early
    assert styles.loc["p01", "gain"] == pytest.approx(1.6, rel=0.05) and styles.loc["p01", "delay"] == pytest.approx(
        0.3, abs=0.05
    )
    assert styles.loc["p02", "gain"] == pytest.approx(0.6, rel=0.05) and styles.loc["p02", "delay"] == pytest.approx(
        -0.2, abs=0.05
    )
    text = (out / "report.md").read_text()
    assert "| " + " | ".join(STYLE_HEADERS) + " |" in text
    for person, row in expected.iterrows():
        cells = [person, number(row["over_under"], 4), number(np.exp(row["over_under"]), 4), number(row["delay"], 4)]
        assert "| " + " | ".join(cells) + " |" in text


def test_data_quality_counts_tasks_and_still_wheels_and_the_label_error(calibration_report):
    _, out, summary, ticks = calibration_report
    quality = pd.DataFrame(summary["calibration_study"]["data_quality"]).set_index("participant")
    assert quality["calibration_tasks"].to_dict() == {"p01": 3, "p02": 3, "p03": 2, "p04": 3, "p05": 0}
    assert quality["practice_tasks"].to_dict() == {"p01": 2, "p02": 2, "p03": 2, "p04": 2, "p05": 0}
    assert quality["still_tasks"].to_dict() == {"p01": 0, "p02": 0, "p03": 0, "p04": 1, "p05": 0}
    scored = ticks[~ticks["task"].isin(PRACTICE)]
    for person, part in scored.groupby("participant"):
        error = part["label"] - part["optimal"]
        assert quality.loc[person, "label_mae"] == pytest.approx(error.abs().mean(), rel=1e-12)
        assert quality.loc[person, "label_bias"] == pytest.approx(error.mean(), rel=1e-12)
    assert summary["calibration_study"]["data_quality"][4]["label_mae"] is None  # p05: no ticks, null in JSON
    assert "Not complete: p03, p05" in (out / "report.md").read_text()


def test_the_style_plane_figure_is_written_and_embedded(calibration_report):
    _, out, _, _ = calibration_report
    figure = out / "figures" / "style_plane.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.stat().st_size > 10_000
    assert base64.b64encode(figure.read_bytes()).decode()[:200] in (out / "report.html").read_text()
    assert "![style_plane](figures/style_plane.png)" in (out / "report.md").read_text()


def test_the_same_store_without_the_calibration_protocol_gets_the_study_report(tmp_path):
    with write_calibration_study(tmp_path / "study.db", protocol=None) as store:
        tables = from_store(store)
    summary = write_report(tables, tmp_path / "report")
    assert list(summary) == ["mindmeld_study"] and len(summary["mindmeld_study"]["could_not_run"]) >= 10


def test_study_dataset_gives_train_the_complete_peoples_calibration_tasks(calibration_report, capsys):
    folder, out, summary, ticks = calibration_report
    data = folder / "people.parquet"
    assert main(["study", "dataset", str(folder), "--out", str(data)]) == 0
    assert "3 participants, 3 tasks, 720 rows (practice tasks task_01, task_02 left out)" in capsys.readouterr().out
    dataset = read_dataset(data)
    assert dataset.participants == ["p01", "p02", "p04"]  # complete only: p03 is in progress, p05 pending
    table = dataset.table
    scored = ticks[ticks["participant"].isin(["p01", "p02", "p04"]) & ~ticks["task"].isin(PRACTICE)]
    scored = scored.sort_values(["participant", "task", "tick"])
    np.testing.assert_array_equal(table["label_0"], scored["label"])
    np.testing.assert_array_equal(table["truth_0"], scored["optimal"])
    np.testing.assert_array_equal(table["time"], scored["time"])
    # the report's style table is `style measure` of that file
    measured = measure_dataset(dataset).set_index("participant")
    styles = pd.DataFrame(summary["calibration_study"]["styles"]).set_index("participant")
    np.testing.assert_allclose(measured["delay"], styles.loc[measured.index, "delay"], rtol=1e-12, atol=1e-14)
    assert main(["study", "dataset", str(folder), "--out", str(folder / "all.csv"), "--all-participants"]) == 0
    assert read_dataset(folder / "all.csv").participants == ["p01", "p02", "p03", "p04"]
    model = folder / "model"
    argv = ["train", str(data), "--out", str(model), "--epochs", "1", "--style-coupling", "affine_residual",
            "--half-width", "2", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    config = json.loads((model / "config.json").read_text())
    assert sorted(config["participants"]) == ["p01", "p02", "p04"]


def test_study_dataset_refuses_a_wrong_file_type_before_reading(calibration_report, capsys):
    folder = calibration_report[0]
    assert main(["study", "dataset", str(folder), "--out", str(folder / "people.txt")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and ".parquet or .csv" in err and not (folder / "people.txt").exists()


def test_study_dataset_takes_only_the_people_or_warns_that_it_pools_bots(tmp_path, capsys):
    """A study tried out with bots and then run with people: training data must not take the bots unasked."""
    write_calibration_study(tmp_path / "study.db", bots=("p02",)).close()
    assert main(["study", "dataset", str(tmp_path), "--out", str(tmp_path / "all.parquet")]) == 0
    captured = capsys.readouterr()
    assert read_dataset(tmp_path / "all.parquet").participants == ["p01", "p02", "p04"]
    assert "pools 2 people and 1 bots (p02); --participants people" in captured.err
    assert main(["study", "dataset", str(tmp_path), "--out", str(tmp_path / "people.parquet"),
                 "--participants", "people"]) == 0  # fmt: skip
    assert read_dataset(tmp_path / "people.parquet").participants == ["p01", "p04"]
    assert "warning" not in capsys.readouterr().err
    assert main(["study", "dataset", str(tmp_path), "--out", str(tmp_path / "bots.csv"), "--participants", "bots"]) == 0
    assert read_dataset(tmp_path / "bots.csv").participants == ["p02"]
    write_calibration_study(tmp_path / "b" / "study.db").close()  # no bots: --participants bots is one line, 2
    capsys.readouterr()
    assert (
        main(["study", "dataset", str(tmp_path / "b"), "--out", str(tmp_path / "x.csv"), "--participants", "bots"]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no complete calibration-group participants among its bots" in err
    assert not (tmp_path / "x.csv").exists()
