"""The reciprocal study in the study store, resumed, and its report: every statistic = the libraries on the export."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from test_reciprocal_study import CLEAN, TASKS

from mindmeld_lfd.analysis.reciprocal import delta_epsilon, rounds_frame
from mindmeld_lfd.analysis.study import from_store
from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import AnalysisError, ConfigError
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.reciprocal_runner import ROUND_EVENT, STORE_FILE, STUDY, run_reciprocal_study
from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig, simulate_reciprocal_study, true_style
from mindmeld_lfd.study.study_folder import CONFIG_FILE
from mindmeld_lfd.teachers.learning import LearnerDistribution

pytestmark = pytest.mark.slow
CONFIG = ReciprocalStudyConfig(
    participants=12,
    rounds=4,
    seed=1,
    population=CLEAN,
    learners=LearnerDistribution(compliance_low=0.9, delay_drift=0.0),
)


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory, styled_model, styled_coach):
    directory = tmp_path_factory.mktemp("reciprocal")
    run_reciprocal_study(directory, styled_model, styled_coach, TASKS, CONFIG, jobs=1)
    return directory


@pytest.fixture(scope="module")
def in_memory(styled_model, styled_coach):
    return simulate_reciprocal_study(styled_model, styled_coach, TASKS, CONFIG)


def _store_rounds(directory):
    with StudyStore.open(directory / STORE_FILE) as store, store.snapshot():
        return rounds_frame(store.participants(STUDY), store.events(STUDY), store.embeddings(STUDY))


def test_the_store_holds_every_round_as_the_study_ran_it(study_dir, in_memory, styled_coach):
    rounds, labels = in_memory
    with StudyStore.open(study_dir / STORE_FILE) as store:
        assert store.study(STUDY).kind == "reciprocal"
        people = store.participants(STUDY).set_index("participant")
        trials = store.trials(STUDY)
        ticks = store.ticks(STUDY)
        embeddings = store.embeddings(STUDY)
        events = store.events(STUDY)
    assert len(people) == 12 and (people["status"] == "complete").all()
    by_condition = rounds.groupby("participant")["condition"].first()
    stored = people["condition_order"].map({"no_feedback": "none"}).fillna(people["condition_order"])
    assert stored.to_dict() == by_condition.to_dict()
    style = json.loads(people.loc["r004", "true_style"])
    assert style == true_style(3, CONFIG)
    first = rounds[(rounds["participant"] == "r004") & (rounds["round"] == 1)].iloc[0]
    assert style["log_gain"] == first["true_log_gain"] and style["delay"] == first["true_delay"]
    assert len(trials) == 12 * 4 * len(TASKS) and set(trials["kind"]) == {"calibration"}
    assert sorted(trials["iteration"].unique()) == [1, 2, 3, 4]
    assert set(trials["condition"]) == {"cooperative", "adversarial", "no_feedback"}
    merged = ticks.merge(
        labels.rename(columns={"round": "iteration", "step": "tick"}), on=["participant", "iteration", "task", "tick"]
    )
    assert len(merged) == len(ticks) == len(labels)
    np.testing.assert_array_equal(merged["label"], merged["label_0"])
    np.testing.assert_array_equal(merged["optimal"], merged["truth_0"])
    assert len(embeddings) == 12 * 4 * 2 and len(events[events["kind"] == ROUND_EVENT]) == 48
    back = _store_rounds(study_dir).set_index(["participant", "round"])
    expected = rounds.set_index(["participant", "round"]).loc[back.index]
    for column in ("epsilon_over_under", "epsilon_delay", "true_log_gain", "dtw_over_under", "quartile_over_under"):
        np.testing.assert_allclose(back[column], expected[column], rtol=1e-12, err_msg=column)
    assert back["message"].fillna("").tolist() == expected["message"].fillna("").tolist()
    np.testing.assert_allclose(np.stack(back["w"]), np.stack(expected["w"]), rtol=1e-12)
    assert (json.loads((study_dir / CONFIG_FILE).read_text())["coach"]["boundary_spearman"]) == pytest.approx(
        styled_coach.axes_.spearman
    )


def test_a_rerun_redoes_only_the_participant_cut_off(study_dir, styled_model, styled_coach):
    before = _store_rounds(study_dir)
    with StudyStore.open(study_dir / STORE_FILE) as store:
        store.reset_participant(STUDY, "r005", force=True)  # as if cut off: nothing of it is left
        store.begin_participant(STUDY, "r005")
        assert len(store.trials(STUDY, participant="r005")) == 0
    status = run_reciprocal_study(study_dir, styled_model, styled_coach, TASKS, CONFIG)
    assert status["participants"]["complete"] == 12 and status["trials"]["calibration"] == 12 * 4 * len(TASKS)
    after = _store_rounds(study_dir)
    pd.testing.assert_frame_equal(before.drop(columns="w"), after.drop(columns="w"))
    with pytest.raises(ConfigError, match="another config.*differs in: seed"):
        run_reciprocal_study(study_dir, styled_model, styled_coach, TASKS, replace(CONFIG, seed=3))


def _friedman_two_levels(first: np.ndarray, last: np.ndarray) -> tuple[float, float]:
    ranks = np.apply_along_axis(stats.rankdata, 1, np.column_stack([first, last]))
    n, k = ranks.shape
    q = 12 / (n * k * (k + 1)) * float((ranks.sum(axis=0) ** 2).sum()) - 3 * n * (k + 1)
    ties = sum(t * (t * t - 1) for row in ranks for t in np.unique(row, return_counts=True)[1])
    q /= 1 - ties / (k * (k * k - 1) * n)  # tie correction, as scipy's friedmanchisquare does it for k >= 3
    return q, float(stats.chi2.sf(q, k - 1))


def test_every_statistic_of_the_report_is_the_library_on_the_export(study_dir, tmp_path, capsys):
    assert main(["report", str(study_dir), "--out", str(tmp_path / "report"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)["reciprocal_study"]
    export_dir = tmp_path / "export"
    assert main(["study", "export", str(study_dir), "--out", str(export_dir)]) == 0
    people = pd.read_parquet(export_dir / "participants.parquet")
    events = pd.read_parquet(export_dir / "events.parquet")
    condition = dict(zip(people["participant"], people["condition_order"].replace({"no_feedback": "none"})))
    rows, last_begin = [], {}
    for p, kind, payload in zip(events["participant"], events["kind"], events["payload"]):  # in time order
        if kind == "begin":  # r005 was redone: its first run's events stay in the history
            rows = [r for r in rows if r["participant"] != p]
            last_begin[p] = True
        elif kind == ROUND_EVENT:
            rows.append({"participant": p, "condition": condition[p], **json.loads(payload)})
    assert len(rows) == 48 and len(last_begin) == 12
    wide = pd.DataFrame(rows).pivot(index="participant", columns="round")
    first, last = wide["epsilon_over_under"][1].abs(), wide["epsilon_over_under"][4].abs()
    delta = first - last
    tests = {t["name"]: t for t in summary["tests"]}
    groups = {c: [p for p in wide.index if condition[p] == c] for c in ("cooperative", "adversarial", "none")}
    checked = 0
    for c, members in groups.items():
        t, p = stats.ttest_rel(first[members], last[members])
        row = tests[f"epsilon_first_last_over_under: repeated-measures ANOVA: {c}: |eps_over_under| round 1 vs round 4"]
        assert row["statistic"] == pytest.approx(t**2, rel=1e-9) and row["p"] == pytest.approx(p, rel=1e-9)
        q, p = _friedman_two_levels(wide["dtw_over_under"][1].abs()[members], wide["dtw_over_under"][4].abs()[members])
        row = tests[f"dtw_friedman_over_under: Friedman: {c}: |dtw_over_under| round 1 vs round 4"]
        assert row["statistic"] == pytest.approx(q, rel=1e-9) and row["p"] == pytest.approx(p, rel=1e-9)
        assert summary["delta_epsilon"][c] == pytest.approx(delta[members].mean(), rel=1e-12)
        checked += 3
    samples = [delta[groups[c]].to_numpy() for c in ("adversarial", "cooperative", "none")]
    f, p = stats.f_oneway(*samples)
    row = tests["delta_epsilon_over_under: one-way ANOVA: delta eps_over_under: cooperative vs adversarial vs none"]
    assert row["statistic"] == pytest.approx(f, rel=1e-9) and summary["anova_p"] == pytest.approx(p, rel=1e-9)
    tukey = stats.tukey_hsd(*samples)
    for (i, a), (j, b) in [((0, "adversarial"), (1, "cooperative")), ((0, "adversarial"), (2, "none")),
                           ((1, "cooperative"), (2, "none"))]:  # fmt: skip
        row = tests[f"delta_epsilon_over_under: Tukey HSD (post hoc): delta eps_over_under: {a} vs {b}"]
        assert row["p"] == pytest.approx(tukey.pvalue[i, j], rel=1e-6, abs=1e-9)
        checked += 1
    true = wide["true_log_gain"][4] - wide["true_log_gain"][1]
    rho, p = stats.spearmanr(true, wide["epsilon_over_under"][4] - wide["epsilon_over_under"][1])
    row = tests["tracking_over_under: Spearman: true change of true_log_gain ~ change of eps_over_under"]
    assert row["statistic"] == pytest.approx(rho, rel=1e-9) and row["p"] == pytest.approx(p, rel=1e-9)
    assert checked == 12 and summary["could_not_run"] == []
    # the feature, not just the plumbing: cooperative advice moved people toward w*, adversarial away
    assert summary["delta_epsilon"]["cooperative"] > 0.1 > -0.1 > summary["delta_epsilon"]["adversarial"]
    assert summary["boundary_spearman"] == pytest.approx(
        json.loads((study_dir / CONFIG_FILE).read_text())["coach"]["boundary_spearman"]["over_under"]
    )
    report = (tmp_path / "report" / "report.md").read_text()
    for figure in ("fig2_epsilon_change_over_under", "fig3_dtw_change_over_under"):
        assert (tmp_path / "report" / "figures" / f"{figure}.png").stat().st_size > 5000
        assert f"figures/{figure}.png" in report
    assert "Table II (objective rows)" in report and "come only from people" in report
    assert summary["subjective"] is None  # a simulated study has no answers: no subjective row
    table = next(line for line in report.splitlines() if line.startswith("| delta eps_over_under |"))
    cells = [c.strip() for c in table.strip("|").split("|")]
    coop = delta[groups["cooperative"]]
    assert cells[1] == f"{coop.mean():.2f} ({coop.std(ddof=1):.2f})"
    # the same in pooled SDs: the root of the one-way ANOVA's error mean square (scipy's F = MS_between / MS_within)
    grand = np.concatenate(samples)
    between = sum(len(x) * (x.mean() - grand.mean()) ** 2 for x in samples) / (len(samples) - 1)
    pooled = np.sqrt(between / f)
    table = next(line for line in report.splitlines() if line.startswith("| delta eps_over_under / pooled SD |"))
    assert [c.strip() for c in table.strip("|").split("|")][1] == f"{coop.mean() / pooled:.2f}"
    standardized = summary["delta_epsilon_standardized_by_dimension"]["over_under"]
    assert standardized["cooperative"] == pytest.approx(coop.mean() / pooled, rel=1e-9)
    assert "| delta eps / pooled SD (paper) | 1.65 | -1.50 | 0.05 | - |" in report
    # every participant began under this process's software, and the report says which
    from mindmeld_lfd.provenance import software_versions, versions_line

    assert summary["software"] == [{"software": software_versions(), "participants": sorted(wide.index)}]
    assert f"Software each participant began with: {versions_line(software_versions())} (12 participants)." in report


def test_a_round_event_without_a_condition_is_refused():
    participants = pd.DataFrame({"participant": ["a"], "condition_order": [""]})
    events = pd.DataFrame({"participant": ["a"], "kind": [ROUND_EVENT], "payload": ['{"round": 1}']})
    embeddings = pd.DataFrame(columns=["participant", "source", "dimension", "vector"])
    with pytest.raises(AnalysisError, match="participant 'a' has a reciprocal_round event but no feedback condition"):
        rounds_frame(participants, events, embeddings)
    with pytest.raises(AnalysisError, match="^no participant has finished a round yet$"):
        rounds_frame(participants, events.iloc[:0], embeddings)


def test_delta_epsilon_is_first_minus_last_magnitude():
    rounds = pd.DataFrame(
        {
            "participant": ["a", "a", "a", "b", "b", "b"],
            "condition": ["cooperative"] * 3 + ["none"] * 3,
            "round": [1, 2, 3] * 2,
            "epsilon_over_under": [-0.8, 0.5, -0.2, 0.1, 0.3, -0.4],
        }
    )
    out = delta_epsilon(rounds).set_index("participant")
    assert out.loc["a", "delta_epsilon"] == pytest.approx(0.6)
    assert out.loc["b", "delta_epsilon"] == pytest.approx(-0.3)
    assert out.loc["b", "signed_change"] == pytest.approx(-0.5)


def test_standardized_means_divide_by_the_pooled_within_condition_sd():
    from mindmeld_lfd.analysis.reciprocal import standardized_means

    values = pd.DataFrame({"condition": ["cooperative"] * 3 + ["none"] * 2, "delta_epsilon": [1.0, 2.0, 3.0, 0.0, 2.0]})
    pooled = np.sqrt((2 * 1.0 + 1 * 2.0) / 3)  # variances 1 and 2 with 2 and 1 degrees of freedom
    out = standardized_means(values)
    assert out == pytest.approx({"cooperative": 2.0 / pooled, "none": 1.0 / pooled}, rel=1e-12)
    assert np.isnan(standardized_means(values.iloc[[0, 3]])["cooperative"])  # one value each: no spread to divide by
    # with equal groups of n, Tukey's studentized range statistic is a difference of these numbers times sqrt(n)
    rng = np.random.default_rng(0)
    groups = {c: rng.normal(mean, 1.0, 9) for c, mean in (("cooperative", 1.0), ("none", 0.0), ("adversarial", -1.0))}
    values = pd.DataFrame(
        {"condition": np.repeat(list(groups), 9), "delta_epsilon": np.concatenate(list(groups.values()))}
    )
    out = standardized_means(values)
    q = (out["cooperative"] - out["none"]) * np.sqrt(9)
    tukey = stats.tukey_hsd(*groups.values())
    assert stats.studentized_range.sf(q, 3, 27 - 3) == pytest.approx(tukey.pvalue[0, 1], rel=1e-9)


def test_study_folder_is_checked(tmp_path, styled_model, styled_coach):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="--out .*file is a file"):
        run_reciprocal_study(tmp_path / "file", styled_model, styled_coach, TASKS, CONFIG)
    with pytest.raises(ConfigError, match="--jobs must be an integer >= 1"):
        run_reciprocal_study(tmp_path / "d", styled_model, styled_coach, TASKS, CONFIG, jobs=0)


def test_simulate_mistakes_are_one_line_and_status_2(tmp_path, capsys):
    args = ["simulate", "reciprocal-study", "--out", str(tmp_path / "s"), "--tasks", str(tmp_path)]
    assert main([*args, "--model", str(tmp_path / "no_model")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mindmeld-lfd: error: ") and "not a MIND MELD model directory" in err[0]
    assert not (tmp_path / "s").exists()  # nothing written before the inputs are known to be good


def test_both_dimensions_are_reported_when_the_robot_spoke_of_both(study_dir, tmp_path):
    from mindmeld_lfd.analysis.reciprocal_report import write_reciprocal_report

    with StudyStore.open(study_dir / STORE_FILE) as store:
        tables = from_store(store)
    both = replace(tables, config={**tables.config, "dimensions": "both"})
    summary = write_reciprocal_report(both, tmp_path)["reciprocal_study"]
    assert summary["dimensions"] == ["over_under", "delay"] and set(summary["anova_p_by_dimension"]) == {
        "over_under",
        "delay",
    }
    delay = {t["name"] for t in summary["tests"] if t["section"].endswith("_delay")}
    assert "dtw_friedman_delay: Friedman: cooperative: |dtw_delay| round 1 vs round 4" in delay
    assert (tmp_path / "figures" / "fig2_epsilon_change_delay.png").is_file()
    # the fixture's learners have no delay drift and heard nothing about delay: said so, not a traceback
    assert any("tracking (delay)" in m and "rank correlation is undefined" in m for m in summary["could_not_run"])
    only = write_reciprocal_report(tables, tmp_path / "ou")["reciprocal_study"]
    assert only["dimensions"] == ["over_under"] and not [t for t in only["tests"] if t["section"].endswith("_delay")]


def test_study_commands_read_a_store_given_by_url_as_by_its_folder(study_dir, tmp_path, capsys):
    # the study app's store is named by --db (a path or a SQLAlchemy URL), not by a runner's folder
    assert main(["study", "export", str(study_dir), "--out", str(tmp_path / "by_dir")]) == 0
    url = f"sqlite:///{study_dir / 'study.db'}"
    assert main(["study", "export", "--db", url, "--out", str(tmp_path / "by_url")]) == 0
    for name in ("participants.parquet", "trials.parquet", "events.parquet"):
        pd.testing.assert_frame_equal(
            pd.read_parquet(tmp_path / "by_dir" / name), pd.read_parquet(tmp_path / "by_url" / name)
        )
    capsys.readouterr()
    assert main(["study", "status", "--db", str(study_dir / "study.db")]) == 0
    assert json.loads(capsys.readouterr().out)["participants"]["complete"] == 12
    for both_or_neither in (["study", "status"], ["study", "status", str(study_dir), "--db", url]):
        assert main(both_or_neither) == 2
        err = capsys.readouterr().err
        assert "give the study folder DIR or --db URL" in err and len(err.strip().splitlines()) == 1
    # report too (a study app's store on PostgreSQL has no folder): the same summary, the store recorded
    assert main(["report", str(study_dir), "--out", str(tmp_path / "report_dir")]) == 0
    assert main(["report", "--db", url, "--out", str(tmp_path / "report_url")]) == 0
    by_dir, by_url = (json.loads((tmp_path / f / "summary.json").read_text()) for f in ("report_dir", "report_url"))
    assert by_url == by_dir
    options = json.loads((tmp_path / "report_url" / "report_config.json").read_text())["options"]
    assert options["dir"] is None and options["store"] == url
    assert f"mindmeld-lfd report --db {url} --out" in (tmp_path / "report_url" / "report.md").read_text()
    capsys.readouterr()
    for both_or_neither in (["report", "--out", "r"], ["report", str(study_dir), "--db", url, "--out", "r"]):
        assert main(both_or_neither) == 2
        err = capsys.readouterr().err
        assert "report: give the study folder DIR or --db URL" in err and len(err.strip().splitlines()) == 1


def test_study_dataset_gives_a_round_s_labels_from_which_the_coach_reads_that_round_s_epsilon(
    study_dir, styled_model, styled_coach, tmp_path, capsys
):
    """``study dataset --round K``: the labels each person's round-K embedding was re-estimated from, so the coach
    reads back the stored round-K epsilon and quartile from the exported file alone (not the message: it depends on
    the person's condition and previous round)."""
    from mindmeld_lfd.tasks.dataset import read_dataset

    out = tmp_path / "round2.parquet"
    assert main(["study", "dataset", str(study_dir), "--round", "2", "--out", str(out)]) == 0
    assert "`mindmeld-lfd coach MODEL" in capsys.readouterr().out
    dataset = read_dataset(out)
    stored = _store_rounds(study_dir)
    second = stored[stored["round"] == 2].set_index("participant")
    assert sorted(dataset.participants) == sorted(second.index) and len(second) == 12
    assert sorted(dataset.tasks()) == sorted(t.name for t in TASKS)
    rows = styled_coach.advise_participants(styled_model, dataset, condition="cooperative")
    for row in rows:
        person = second.loc[row["participant"]]
        assert row["epsilon_over_under"] == pytest.approx(person["epsilon_over_under"], rel=1e-9, abs=1e-12)
        assert row["quartile"] == person["quartile_over_under"]
    first = read_dataset(_round_file(study_dir, tmp_path, 1))
    assert not first.table["label_0"].equals(dataset.table["label_0"])  # another round's labels, not the same ones

    for option, message in (
        (["--round", "5"], "--round 5: study 'reciprocal-study' has rounds 1-4"),
        ([], "give --round K"),
        (["--round", "2", "--all-participants"], "--all-participants is for a MIND MELD study"),
    ):
        assert main(["study", "dataset", str(study_dir), "--out", str(tmp_path / "x.parquet"), *option]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "x.parquet").exists()


def _round_file(study_dir, tmp_path, round_: int):
    path = tmp_path / f"round{round_}.parquet"
    assert main(["study", "dataset", str(study_dir), "--round", str(round_), "--out", str(path)]) == 0
    return path
