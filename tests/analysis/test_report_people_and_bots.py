"""People and bots in one study app study: the report counts each, warns at the top when it pools them, and
``report --participants people|bots`` analyses one kind only (every frame of the tables, one place)."""

from __future__ import annotations

import json
import re
import warnings

import pytest
from synthetic_store import reciprocal_tables, write_calibration_study, write_study

from mindmeld_lfd.analysis import participant_kinds, reciprocal_report
from mindmeld_lfd.analysis.study import StudyTables, from_store
from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import AnalysisError

BOTS = ("p05", "p06", "p08", "p10")
"""Four of the eight test participants (p03-p10) are bots; the three calibration participants are people."""
WARNING = re.compile(r"^> \*\*Warning:\*\* This study has 7 people and 4 bots .*--participants people", re.M)


def _report(folder, out, *options) -> tuple[dict, str, str, dict]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = main(["report", str(folder), "--out", str(out), "--json", *options])
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())["mindmeld_study"]
    config = json.loads((out / "report_config.json").read_text())
    return summary, (out / "report.md").read_text(), (out / "report.html").read_text(), config


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mixed")
    write_study(folder / "study.db", n_test=8, iterations=3, tasks=1, bots=BOTS, people_study=True).close()
    return folder


@pytest.fixture(scope="module")
def reports(mixed, tmp_path_factory):
    return {kind: _report(mixed, tmp_path_factory.mktemp(kind), "--participants", kind)
            for kind in ("all", "people")}  # fmt: skip


def test_a_mixed_study_s_report_counts_people_and_bots_and_warns_at_the_top(reports):
    summary, markdown, html, _ = reports["all"]
    assert summary["people_and_bots"] == {"people": 7, "bots": 4, "analysed": "all"}
    assert WARNING.search(markdown)
    assert markdown.index("> **Warning:**") < markdown.index("## Study")  # above everything it pools
    study = markdown.split("## Study\n", 1)[1].split("\n## ", 1)[0]
    assert "Participants: 7 people, 4 bots (synthetic teachers of `mindmeld-lfd bot`" in study
    assert "11 participants (3 calibration, 8 test)" in study
    # nobody answered a questionnaire: said of a people study as such, not as of a simulation
    assert "No survey data in this study (none of its participants has answered a questionnaire yet)" in markdown
    assert "<p class='warning'>Warning: This study has 7 people and 4 bots" in html


def test_participants_people_analyses_only_the_people(reports):
    everyone = reports["all"][0]
    summary, markdown, _, config = reports["people"]
    assert config["options"]["participants"] == "people" and config["command"].endswith("--participants people")
    assert summary["people_and_bots"] == {"people": 7, "bots": 4, "analysed": "people"}
    assert "> **Warning:**" not in markdown
    study = markdown.split("## Study\n", 1)[1].split("\n## ", 1)[0]
    assert "7 participants (3 calibration, 4 test)" in study
    assert "This report analyses only the people (`--participants people`): the 4 bots are left out" in study
    # each condition's participants and evaluations: 8 test participants in all, the 4 people alone
    for condition in ("mindmeld", "dagger", "bc"):
        assert everyone["conditions"][condition]["participants"] == 8
        assert summary["conditions"][condition]["participants"] == 4
        assert summary["conditions"][condition]["evaluations"] == 4 * 3
    rm_anova = next(t for t in summary["tests"] if t["section"] == "distance")
    assert rm_anova["n"] == 4 and next(t for t in everyone["tests"] if t["section"] == "distance")["n"] == 8


def test_participants_bots_keeps_only_the_bots_in_every_frame(mixed):
    from mindmeld_lfd.store import StudyStore

    with StudyStore.open(mixed / "study.db") as store:
        tables = from_store(store)
    bots = participant_kinds.select_participants(tables, "bots")
    for name in ("trials", "participants", "embeddings", "surveys", "ticks", "events", "rollout_ticks"):
        frame = getattr(bots, name)
        assert set(frame["participant"]) <= set(BOTS), name
    assert set(bots.participants["participant"]) == set(BOTS) and set(bots.trials["participant"]) == set(BOTS)
    assert bots.participant_kinds == {"people": 7, "bots": 4, "analysed": "bots"}
    assert participant_kinds.select_participants(tables, "all").participants.equals(tables.participants)


def test_a_simulated_study_has_no_people_and_bots_counts(tmp_path, capsys):
    """No link event: not a study app's study; its participants (synthetic, all) give no counts and no warning,
    and --participants people finds nobody: one line, status 2."""
    write_study(tmp_path / "study.db", n_test=3, iterations=2, bots=("p00", "p01", "p02", "p03", "p04", "p05")).close()
    summary, markdown, _, _ = _report(tmp_path, tmp_path / "report")
    assert summary["people_and_bots"] is None
    assert "Participants:" not in markdown and "> **Warning:**" not in markdown
    capsys.readouterr()
    status = main(["report", str(tmp_path), "--out", str(tmp_path / "people"), "--participants", "people"])
    err = capsys.readouterr().err
    assert status == 2 and "--participants people: study 'mindmeld-study' has no people" in err, err


def _reciprocal_tables(people: int = 6) -> StudyTables:
    """``people`` people (p001, ...) and 9 - ``people`` bots of a Reciprocal study app study (link events), each with
    two rounds (the server stores no true style: null)."""
    conditions = ("cooperative", "adversarial", "no_feedback")
    names = [f"p{i:03d}" for i in range(1, 10)]
    events = [(p, "participant_link", json.dumps({"token_sha256": "0"})) for p in names]
    events += [
        (p, "reciprocal_round", json.dumps({"round": k, "epsilon_over_under": 0.5 - 0.1 * k * (i % 3) + 0.01 * i * k,
                                            "dtw_over_under": 0.1 * k, "true_log_gain": None}))
        for i, p in enumerate(names)
        for k in (1, 2)
    ]  # fmt: skip
    participants = {
        "participant": names,
        "condition_order": [conditions[i % 3] for i in range(9)],
        "synthetic": [i >= people for i in range(9)],
    }
    return reciprocal_tables(participants, events)


def test_the_reciprocal_report_counts_warns_and_selects_too(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = reciprocal_report.write_reciprocal_report(_reciprocal_tables(), tmp_path / "all")["reciprocal_study"]
        people = participant_kinds.select_participants(_reciprocal_tables(), "people")
        only = reciprocal_report.write_reciprocal_report(people, tmp_path / "people")["reciprocal_study"]
    markdown = (tmp_path / "all" / "report.md").read_text()
    assert summary["people_and_bots"] == {"people": 6, "bots": 3, "analysed": "all"}
    assert markdown.index("> **Warning:** This study has 6 people and 3 bots") < markdown.index("## Reciprocal study")
    assert "Participants: 6 people, 3 bots" in markdown and "9 participants (3 Cooperative" in markdown
    assert "questionnaires; none of this study's participants has answered one yet, so" in markdown
    assert only["people_and_bots"] == {"people": 6, "bots": 3, "analysed": "people"}
    people_md = (tmp_path / "people" / "report.md").read_text()
    assert "> **Warning:**" not in people_md and "6 participants (2 Cooperative, 2 Adversarial, 2 None)" in people_md


BOTS_ONLY = "## Warning: bots only, no evidence about people"
NO_EVIDENCE = re.compile(
    r"^> \*\*Warning:\*\* Every participant analysed here is a bot: (\d+) bots \(synthetic teachers of "
    r"`mindmeld-lfd bot`\), so this report is a dry run of the pipeline, not a study of people\.(.*) Bots answer "
    r"every questionnaire, the demographics form included, with seeded random draws over each item's range, so no "
    r"test, questionnaire or demographic figure here is evidence about people\.$",
    re.M,
)
FEEDBACK = " Bots do not act on the Reciprocal feedback (a bot's style does not learn from what the robot says)."
BOT_STYLE = "the study app does not store a bot's true style, which the bot keeps to itself"


def test_an_all_bot_reciprocal_study_says_its_results_are_no_evidence_about_people(tmp_path):
    """9 bots of `mindmeld-lfd bot` got "0 people, 9 bots" and tests, demographics and questionnaire counts beside
    the paper's, with no warning; and "No true styles stored (people, ...)" though nobody was a person."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reciprocal_report.write_reciprocal_report(_reciprocal_tables(people=0), tmp_path / "bots")
        mixed = _reciprocal_tables()
        reciprocal_report.write_reciprocal_report(mixed, tmp_path / "all")
        only_bots = participant_kinds.select_participants(mixed, "bots")
        reciprocal_report.write_reciprocal_report(only_bots, tmp_path / "only-bots")
        people = participant_kinds.select_participants(mixed, "people")
        reciprocal_report.write_reciprocal_report(people, tmp_path / "people")
    markdown = (tmp_path / "bots" / "report.md").read_text()
    found = NO_EVIDENCE.search(markdown)
    assert found and found.groups() == ("9", FEEDBACK)
    assert (
        markdown.index(BOTS_ONLY) < markdown.index("## Reciprocal study")
        and "Participants: 0 people, 9 bots" in markdown
    )
    assert f"No true styles stored ({BOT_STYLE}): nothing to compare." in markdown
    # --participants bots analyses bots only too; pooled, or people alone: no such box, the reason their own
    only = (tmp_path / "only-bots" / "report.md").read_text()
    assert NO_EVIDENCE.search(only).groups() == ("3", FEEDBACK) and f"({BOT_STYLE})" in only
    pooled = (tmp_path / "all" / "report.md").read_text()
    assert BOTS_ONLY not in pooled and f"No true styles stored (people have none, and {BOT_STYLE})" in pooled
    alone = (tmp_path / "people" / "report.md").read_text()
    assert BOTS_ONLY not in alone and "No true styles stored (people have none): nothing to compare." in alone


def test_an_all_bot_mindmeld_study_says_so_and_a_simulated_one_does_not(tmp_path):
    """The MIND MELD study report: the box without the Reciprocal sentence; the study app stores no bot's true style,
    and the refusal of the true-style check says so; a simulated study's synthetic teachers get no box."""
    import dataclasses

    from mindmeld_lfd.analysis.report import write_report
    from mindmeld_lfd.store import StudyStore

    everyone = tuple(f"p{i:02d}" for i in range(7))
    write_study(tmp_path / "study.db", n_test=4, iterations=2, tasks=1, bots=everyone, people_study=True).close()
    with StudyStore.open(tmp_path / "study.db") as store:
        tables = from_store(store)
    as_served = dataclasses.replace(tables, participants=tables.participants.assign(true_style=None))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = write_report(as_served, tmp_path / "bots")["mindmeld_study"]
    markdown = (tmp_path / "bots" / "report.md").read_text()
    found = NO_EVIDENCE.search(markdown)
    assert found and found.groups() == ("7", "")
    assert markdown.index(BOTS_ONLY) < markdown.index("## Study")
    assert (
        f"measures ~ true style: no true styles stored ({BOT_STYLE}): the synthetic-teacher check does not apply"
        in summary["could_not_run"]
    )
    simulated = tmp_path / "simulated"
    write_study(simulated / "study.db", n_test=4, iterations=2, tasks=1, bots=everyone).close()
    _, simulated_md, _, _ = _report(simulated, tmp_path / "simulated-report")
    assert BOTS_ONLY not in simulated_md and "> **Warning:**" not in simulated_md


def test_an_unknown_kind_is_refused():
    with pytest.raises(AnalysisError, match="--participants 'robots': give one of all, people, bots"):
        participant_kinds.select_participants(_reciprocal_tables(), "robots")


def test_a_study_with_nobody_yet_is_not_called_a_simulation():
    """It said "has no people (0 participants, all synthetic teachers of a simulation)"."""
    import dataclasses

    tables = _reciprocal_tables()
    nobody = dataclasses.replace(tables, participants=tables.participants.iloc[:0], events=tables.events.iloc[:0])
    with pytest.raises(AnalysisError, match=r"has no people \(no participants yet\); give another kind"):
        participant_kinds.select_participants(nobody, "people")


def test_the_calibration_study_s_report_counts_warns_and_selects_too(tmp_path):
    """A calibration-protocol study (the study app's first protocol) with 2 people and 1 bot, one task each."""

    from mindmeld_lfd.analysis.report import write_report
    from mindmeld_lfd.store import StudyStore

    write_calibration_study(tmp_path / "study.db")
    with StudyStore.open(tmp_path / "study.db") as store:
        tables = from_store(store)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        everyone = write_report(tables, tmp_path / "all")["calibration_study"]
        people = write_report(participant_kinds.select_participants(tables, "people"), tmp_path / "people")
    markdown = (tmp_path / "all" / "report.md").read_text()
    assert everyone["people_and_bots"] == {"people": 2, "bots": 1, "analysed": "all"}
    assert markdown.index("> **Warning:** This study has 2 people and 1 bot") < markdown.index("## Calibration study")
    assert "Participants: 2 people, 1 bot (synthetic" in markdown
    people = people["calibration_study"]
    assert people["people_and_bots"]["analysed"] == "people" and people["participants"]["total"] == 2
    assert [row["participant"] for row in people["data_quality"]] == ["p001", "p002"]
    people_md = (tmp_path / "people" / "report.md").read_text()
    assert "> **Warning:**" not in people_md and "the 1 bot is left out of every table" in people_md
    # the command the report gives to train on these people takes only the people (the dataset would pool the bot)
    for text in (markdown, people_md):
        assert "`mindmeld-lfd study dataset DIR --out people.parquet --participants people`" in text


def test_study_summary_warns_that_it_pools_bots_and_takes_one_kind(mixed, capsys):
    """`study summary` counted the bots as "people" in its table, with no word of it."""
    capsys.readouterr()
    assert main(["study", "summary", str(mixed), "--json"]) == 0
    captured = capsys.readouterr()
    everyone = json.loads(captured.out)["conditions"]
    assert "pools 4 people and 4 bots (p05, p06, p08, p10); --participants people" in captured.err
    assert main(["study", "summary", str(mixed), "--json", "--participants", "people"]) == 0
    captured = capsys.readouterr()
    people = json.loads(captured.out)["conditions"]
    assert "warning" not in captured.err
    for condition in ("bc", "dagger", "mindmeld"):
        assert (everyone[condition]["participants"], people[condition]["participants"]) == (8, 4)
    assert main(["study", "summary", str(mixed), "--json", "--participants", "bots"]) == 0
    assert json.loads(capsys.readouterr().out)["conditions"]["mindmeld"]["participants"] == 4


def test_study_summary_warns_only_of_the_bots_it_counts_and_refuses_a_kind_it_lacks(tmp_path, capsys):
    """A bot part-way through was named in the warning though the summary counts complete people only; a kind the
    study has none of printed a table of zeros with status 0."""
    from synthetic_store import STUDY, _trial

    from mindmeld_lfd.store import ParticipantRecord, StudyStore

    with write_study(tmp_path / "study.db", n_test=4, iterations=2, tasks=1, people_study=True) as store:
        store.add_participants(STUDY, [ParticipantRecord("b01", "test", ("bc", "dagger", "mindmeld"), synthetic=True)])
        store.begin_participant(STUDY, "b01")
        store.record_trial(STUDY, _trial("b01", "evaluation", "bc", 1, "test_1"))
    capsys.readouterr()
    assert main(["study", "summary", str(tmp_path), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["conditions"]["bc"]["participants"] == 4 and "warning" not in captured.err
    with StudyStore.open(tmp_path / "study.db") as store:
        store.mark_complete(STUDY, "b01")
    assert main(["study", "summary", str(tmp_path), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["conditions"]["bc"]["participants"] == 5 and "1 bots (b01)" in captured.err
    simulated = tmp_path / "simulated"
    write_study(simulated / "study.db", n_test=3, iterations=2, bots=("p00", "p01", "p02", "p03", "p04", "p05")).close()
    assert main(["study", "summary", str(simulated), "--participants", "people"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--participants people: study 'mindmeld-study' has no people" in err
