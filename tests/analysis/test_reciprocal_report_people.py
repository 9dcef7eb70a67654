"""The Reciprocal report of a study app's study: an empty one says nobody has finished a round or answered yet (not
the store's event names, not "a simulated study"), the Study section names the model and coach the study ran on and
the bots' population seed, and the one-way ANOVA of delta epsilon, its Tukey contrasts and Table II's p refuse
below MIN_SUBJECTS people per condition, as the repeated-measures ANOVA does."""

from __future__ import annotations

import dataclasses
import json
import warnings
from datetime import UTC, datetime

import pytest
from synthetic_store import reciprocal_tables

from mindmeld_lfd.analysis import reciprocal_report
from mindmeld_lfd.analysis.reciprocal import delta_epsilon_anova, rounds_frame, table_two
from mindmeld_lfd.analysis.repeated import TooFewParticipants
from mindmeld_lfd.analysis.results import MIN_SUBJECTS
from mindmeld_lfd.cli import main
from mindmeld_lfd.store import EventRecord, ParticipantRecord, StudyRecord, StudyStore

IDENTITY = {"config.json": "c0ffee" + "0" * 58, "weights.pt": "beef" + "1" * 60}
APP_CONFIG = {  # what `serve --protocol reciprocal-study` stores (web.study_records.people_files), shortened
    "protocol": "reciprocal-study",
    "rounds": 2,
    "dimensions": "over_under",
    "meld_model": "/lab/models/m1",
    "model_identity": IDENTITY,
    "questionnaires": None,
    "coach_file": "/lab/models/m1/coach.json",
    "coach": {"boundary_spearman": {"over_under": 0.8}, "calibration_participants": 8},
}
MODEL_LINE = (
    "MIND MELD model: /lab/models/m1 (config.json SHA-256 c0ffee000000, weights.pt SHA-256 beef11111111); coach "
    "/lab/models/m1/coach.json, its quartile edges from 8 calibration participants."
)
STORE_CONDITIONS = ("cooperative", "adversarial", "no_feedback")


def _write(tables, out) -> tuple[dict, str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = reciprocal_report.write_reciprocal_report(tables, out)["reciprocal_study"]
    return summary, (out / "report.md").read_text()


def _study(sizes=(4, 4, 4), config=APP_CONFIG, seeds=None):
    """A study app's Reciprocal study: ``sizes`` people per condition, each with two rounds (delta eps set apart by
    condition, with spread); ``seeds``: participant -> the population seed its ``synthetic`` event records."""
    events, names, conditions = [], [], []
    for c, (condition, n) in enumerate(zip(STORE_CONDITIONS, sizes, strict=True)):
        for i in range(n):
            name = f"{condition[0]}{i}"
            names.append(name)
            conditions.append(condition)
            events.append((name, "participant_link", json.dumps({"token_sha256": "0"})))
            first, last = 0.5 + 0.03 * i, 0.5 + 0.03 * i - (0.2 - 0.2 * c) + 0.01 * i * i
            events += [
                (
                    name,
                    "reciprocal_round",
                    json.dumps(
                        {"round": k, "epsilon_over_under": eps, "dtw_over_under": 0.1 * k, "true_log_gain": None}
                    ),
                )
                for k, eps in ((1, first), (2, last))
            ]
    for name, seed in (seeds or {}).items():
        events.append((name, "synthetic", json.dumps({"population_seed": seed})))
    participants = {
        "participant": names,
        "condition_order": conditions,
        "synthetic": [n in (seeds or {}) for n in names],
    }
    return dataclasses.replace(reciprocal_tables(participants, events), config=dict(config), seed=3)


def test_an_empty_study_app_study_says_nobody_has_finished_a_round_or_answered(tmp_path, capsys):
    """Its report said "the study has no reciprocal_round events" and "a simulated study has none"."""
    store = StudyStore.create(tmp_path / "empty.db")
    store.add_study(StudyRecord("reciprocal-study", "reciprocal", APP_CONFIG, 3))
    store.close()
    assert main(["report", "--db", str(tmp_path / "empty.db"), "--out", str(tmp_path / "r")]) == 0
    capsys.readouterr()
    markdown = (tmp_path / "r" / "report.md").read_text()
    assert "> **Could not run:** the rounds of the study: no participant has finished a round yet" in markdown
    assert "reciprocal_round" not in markdown
    assert (
        "questionnaires; none of this study's participants has answered one yet, so this report gives no subjective "
        "result." in markdown
    )
    assert "simulated" not in markdown
    assert MODEL_LINE in markdown  # which model it runs on, though nobody has a round yet


def test_an_empty_simulated_study_still_says_a_simulation_has_no_answers(tmp_path):
    config = {"protocol": "reciprocal-study", "rounds": 2, "model": "runs/model", "coach": {}}
    tables = dataclasses.replace(reciprocal_tables({"participant": [], "condition_order": []}, []), config=config)
    _, markdown = _write(tables, tmp_path)
    assert "questionnaires; a simulated study has none, so this report gives no subjective result." in markdown
    assert "MIND MELD model: runs/model." in markdown


def test_the_study_section_names_the_model_the_coach_and_the_bots_population_seed(tmp_path):
    seeds = {"c0": 7, "c1": 7, "a0": 7, "n0": 9}
    summary, markdown = _write(_study(seeds=seeds), tmp_path)
    study = markdown.split("## Reciprocal study", 1)[1].split("\n## ", 1)[0]
    assert MODEL_LINE in study
    assert (
        "Bots of population seeds 7 (3 bots) and 9 (1 bot) (`mindmeld-lfd bot --seed`); the study's seed 3 "
        "(`serve --seed`) is not theirs." in study
    )
    assert summary["model"] == {
        "path": "/lab/models/m1",
        "identity": IDENTITY,
        "coach_file": "/lab/models/m1/coach.json",
        "calibration_participants": 8,
    }
    _, one = _write(_study(seeds={"c0": 7}), tmp_path / "one")
    assert "Bots of population seed 7 (1 bot) (`mindmeld-lfd bot --seed`)" in one
    _, none = _write(_study(), tmp_path / "people")
    assert "Bots of population seed" not in none and MODEL_LINE in none


def test_the_anova_of_delta_epsilon_and_tukey_refuse_below_min_subjects_per_condition(tmp_path):
    assert MIN_SUBJECTS == 4
    tables = _study((4, 4, 3))
    rounds = rounds_frame(tables.participants, tables.events, tables.embeddings)
    message = (
        "the one-way ANOVA of delta eps_over_under (and its Tukey contrasts) needs at least 4 participants with both "
        "rounds in every condition; none has 3 (4 cooperative, 4 adversarial, 3 none)"
    )
    with pytest.raises(TooFewParticipants) as refused:
        delta_epsilon_anova(rounds)
    assert str(refused.value) == message and (refused.value.have, refused.value.need) == (3, 4)
    # a condition whose people have no last round yet counts as 0 there, not as absent from the design
    started = rounds[~((rounds["condition"] == "none") & (rounds["round"] == 2))]
    with pytest.raises(TooFewParticipants, match=r"; none has 0 \(4 cooperative, 4 adversarial, 0 none\)$"):
        delta_epsilon_anova(started)
    # Table II says why it has no p, and the report's could-not-run box names the condition and the count
    _, rows = table_two(rounds)
    assert rows[0][-1] == "not run: 3 in none, needs 4"
    summary, markdown = _write(tables, tmp_path)
    assert f"ANOVA of delta eps_over_under: {message}" in summary["could_not_run"]
    assert f"> **Could not run:** ANOVA of delta eps_over_under: {message}" in markdown
    assert summary["anova_p"] is None
    assert "| delta eps_over_under | " in markdown and "| not run: 3 in none, needs 4 |" in markdown


def test_the_anova_runs_with_min_subjects_in_every_condition(tmp_path):
    tables = _study((4, 4, 4))
    rounds = rounds_frame(tables.participants, tables.events, tables.embeddings)
    frame = delta_epsilon_anova(rounds)
    assert list(frame["test"]) == ["one-way ANOVA"] + ["Tukey HSD (post hoc)"] * 3
    assert frame["n"].iloc[0] == 12
    _, rows = table_two(rounds)
    assert rows[0][-1].startswith("p ")
    summary, _ = _write(tables, tmp_path)
    assert 0 <= summary["anova_p"] < 1
    assert not any(m.startswith("ANOVA of delta eps") for m in summary["could_not_run"])


def test_the_empty_store_helpers_match_what_serve_stores():
    """The config keys the report reads are those the study app writes (web.study_records.people_files)."""
    from mindmeld_lfd.web.protocol_inputs import StudyOptions
    from mindmeld_lfd.web.study_records import people_files

    files = people_files(StudyOptions(meld_model="m"), None, IDENTITY)
    assert {"meld_model", "model_identity"} <= set(files) and files["model_identity"] == IDENTITY
    assert reciprocal_report.model_record({**files, "coach_file": "c.json"})["identity"] == IDENTITY


def test_population_seeds_read_the_synthetic_events_as_the_store_does(tmp_path):
    store = StudyStore.create(tmp_path / "s.db")
    store.add_study(StudyRecord("s", "reciprocal", {}, 0))
    store.add_participants("s", [ParticipantRecord(n, "test", ("cooperative",)) for n in ("b1", "b2", "p1")])
    for name, seed in (("b1", 7), ("b2", 11)):
        store.record_event("s", EventRecord(name, "synthetic", datetime.now(UTC), {"population_seed": seed}))
    try:
        assert (
            reciprocal_report.population_seeds(store.events("s"))
            == store.population_seeds("s")
            == {
                "b1": 7,
                "b2": 11,
            }
        )
    finally:
        store.close()


def test_the_one_way_anova_refuses_condition_names_that_are_not_the_papers():
    """rounds.parquet's `condition` is the store's (no_feedback); the ANOVA takes the paper's names only, so a frame
    of the store's names cannot run three groups under the labels of two."""
    import pandas as pd

    from mindmeld_lfd.analysis.reciprocal import one_way_anova_tukey
    from mindmeld_lfd.analysis.reciprocal_subjective import subjective_test
    from mindmeld_lfd.errors import AnalysisError

    values = [1.0, 2.0, 3.0, 4.0]
    data = pd.DataFrame({"condition": ["cooperative"] * 4 + ["adversarial"] * 4 + ["no_feedback"] * 4, "d": values * 3})
    with pytest.raises(AnalysisError, match=r"conditions no_feedback are not the paper's"):
        one_way_anova_tukey(data, "d", "delta eps")
    # a condition asked for: the test runs on it alone, not on every group of the frame
    paper = data.assign(condition=data["condition"].replace({"no_feedback": "none"}))
    two = one_way_anova_tukey(paper, "d", "delta eps", conditions=["cooperative", "adversarial"])
    assert two["groups"].iloc[0] == "delta eps: cooperative vs adversarial" and len(two) == 2  # ANOVA + 1 contrast
    # the subjective rows: a condition of the study with no answer yet refuses the test rather than dropping out
    answers = paper[paper["condition"] != "none"].rename(columns={"d": "value"}).assign(metric="trust")
    with pytest.raises(TooFewParticipants, match=r"none has 0"):
        subjective_test(answers, "trust", ["cooperative", "adversarial", "none"])
    assert len(subjective_test(answers, "trust")) == 2  # without the study's conditions: the two answered
