"""The report on a tiny synthetic store: sections, figures, Markdown = JSON, and statistics = the libraries on the export."""

from __future__ import annotations

import json
import re
import warnings

import numpy as np
import pandas as pd
import pingouin as pg
import pytest
import statsmodels.api as sm
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.duration.survfunc import SurvfuncRight, survdiff
from synthetic_store import STUDY, write_study

from mindmeld_lfd.analysis.render import TEST_HEADERS, number
from mindmeld_lfd.cli import main
from mindmeld_lfd.store import export_study

SECTIONS = (
    "Study",
    "H3: reaching the goal (Fig. 4, Kaplan-Meier and log-rank)",
    "H3: how often the goal was reached (Poisson GEE)",
    "H3: final distance to the goal (Table I, Fig. 5)",
    "Ordering effects and covariates",
    "H1: MIND MELD's label improvement",
    "Label quality on the LfD rollouts",
    "H2: embeddings and DTW measures",
    "H4: DTW measures and MIND MELD's advantage over DAgger (Fig. 6)",
    "Synthetic teachers: measures against the true style",
    "Questionnaires (trust, workload, likeability, intelligence, prior experience)",
    "Table I (differences between the agents)",
    "Paper vs this run",
)
FIGURES = ("fig4_goal_probability", "fig5_distance", "fig6_delay_advantage", "embedding_space")


def _run_report(study_dir, out, capsys) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = main(["report", str(study_dir), "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "Traceback" not in captured.err
    return json.loads(captured.out)


def _exported_study(folder):
    """The seed-1 synthetic study in ``folder / "study.db"`` and its export: ``(folder, export folder)``."""
    store = write_study(folder / "study.db", seed=1, surveys=True)
    export = folder / "export"
    export_study(store, STUDY, export)
    store.close()
    return folder, export


def _report(study_folder, out):
    """``mindmeld-lfd report`` of the study into ``out``: ``(out, summary.json)``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = main(["report", str(study_folder), "--out", str(out), "--json"])
    assert status == 0
    return out, json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    return _exported_study(tmp_path_factory.mktemp("study"))


@pytest.fixture(scope="module")
def report(study, tmp_path_factory):
    return _report(study[0], tmp_path_factory.mktemp("report"))


def _test(summary: dict, section: str, test: str, groups: str) -> dict:
    found = [
        t
        for t in summary["mindmeld_study"]["tests"]
        if (t["section"], t["test"], t["groups"]) == (section, test, groups)
    ]
    assert len(found) == 1, (section, test, groups)
    return found[0]


def test_every_section_and_figure_is_there(report):
    out, summary = report
    markdown = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for title in SECTIONS:
        assert f"## {title}\n" in markdown
        assert f"<h2>{title.replace(chr(39), '&#x27;')}</h2>" in html
    for name in FIGURES:
        path = out / "figures" / f"{name}.png"
        assert path.is_file() and path.stat().st_size > 5000
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"figures/{name}.png" in markdown
    # self-contained: each figure embedded as base64, no external image
    assert html.count("src='data:image/png;base64,") == len(FIGURES)
    assert not re.search(r"src=['\"](?!data:)", html)
    assert markdown.count("Made by: mindmeld-lfd report ") == len(FIGURES)
    # the one test of this store that cannot run (neither DAgger nor BC reached the goal 4 times) is listed
    assert summary["mindmeld_study"]["could_not_run"] == [
        "log-rank, goal reached 4x (pairwise): dagger vs bc: no events (events 0 vs 0)"
    ]
    assert set(summary["mindmeld_study"]["conditions"]) == {"mindmeld", "dagger", "bc"}
    from mindmeld_lfd.provenance import software_versions, versions_line

    (group,) = summary["mindmeld_study"]["software"]  # every participant began in this process
    assert group["software"] == software_versions() and len(group["participants"]) == 9  # the synthetic store's nine
    assert f"Software each participant began with: {versions_line(software_versions())}" in markdown


def _markdown_test_rows(markdown: str) -> list[list[str]]:
    rows, inside = [], False
    header = "| " + " | ".join(TEST_HEADERS) + " |"
    for line in markdown.splitlines():
        if line == header:
            inside = True
            continue
        if inside and line.startswith("|---"):
            continue
        if inside and line.startswith("| "):
            rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]])
        else:
            inside = False
    return rows


def test_markdown_numbers_equal_the_json(report):
    out, summary = report
    rows = _markdown_test_rows((out / "report.md").read_text())
    tests = summary["mindmeld_study"]["tests"]
    assert len(rows) == len(tests) > 60
    for cells, record in zip(rows, tests):
        test, groups, statistic, df, p, p_holm = cells[:6]
        assert (test, groups) == (record["test"], record["groups"])
        for cell, value in ((statistic, record["statistic"]), (p, record["p"]), (p_holm, record["p_adjusted"])):
            assert cell == number(value)
            if value is not None:
                assert float(cell) == pytest.approx(value, rel=1e-5, abs=1e-12)
        assert df.split(",")[0] == number(record["df"])
        if record["effect"] is not None:
            assert cells[6].startswith(number(record["effect"]) + " (")


def _goal_events(trials: pd.DataFrame, k: int) -> pd.DataFrame:
    rows = []
    for (_participant, condition), g in trials.sort_values("iteration").groupby(["participant", "condition"]):
        reached = g["goal_reached"].astype(int).cumsum().to_numpy()
        hit = np.flatnonzero(reached >= k)
        end = g["iteration"].to_numpy()[hit[0]] if hit.size else g["iteration"].max()
        rows.append((condition, float(end), int(hit.size > 0)))
    return pd.DataFrame(rows, columns=["condition", "duration", "event"])


def test_report_statistics_equal_the_libraries_on_the_export(report, study):
    _, summary = report
    export = study[1]
    trials = pd.read_parquet(export / "trials.parquet")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k in (1, 2, 3, 4):
            events = _goal_events(trials, k)
            statistic, p = survdiff(events["duration"], events["event"], events["condition"])
            ours = _test(summary, "logrank", f"log-rank, goal reached {k}x", "mindmeld vs dagger vs bc")
            assert ours["statistic"] == pytest.approx(statistic, rel=1e-9) and ours["p"] == pytest.approx(p, rel=1e-9)
            a, b = (events[events["condition"] == c] for c in ("mindmeld", "bc"))
            direct = stats.logrank(
                stats.CensoredData.right_censored(a["duration"], 1 - a["event"]),
                stats.CensoredData.right_censored(b["duration"], 1 - b["event"]),
            )
            ours = _test(summary, "logrank", f"log-rank, goal reached {k}x (pairwise)", "mindmeld vs bc")
            assert ours["statistic"] == pytest.approx(float(direct.statistic) ** 2, rel=1e-9)
        counts = trials.groupby(["participant", "condition"])["goal_reached"].agg(["sum", "size"]).reset_index()
        counts.columns = ["participant", "condition", "goals", "evaluations"]
        gee = smf.gee(
            "goals ~ C(condition, Treatment('mindmeld'))", "participant", counts, offset=np.log(counts["evaluations"]),
            family=sm.families.Poisson(), cov_struct=sm.cov_struct.Exchangeable(),
        ).fit()  # fmt: skip
        for other in ("dagger", "bc"):
            coef = gee.params[f"C(condition, Treatment('mindmeld'))[T.{other}]"]
            ours = _test(summary, "poisson", "Poisson GEE rate ratio", f"mindmeld vs {other}")
            assert ours["effect"] == pytest.approx(np.exp(-coef), rel=1e-6)
        means = trials.groupby(["participant", "condition"])["final_distance"].mean().reset_index()
        anova = pg.rm_anova(means, dv="final_distance", within="condition", subject="participant").iloc[0]
        ours = _test(summary, "distance", "repeated-measures ANOVA", "mindmeld vs dagger vs bc")
        assert ours["statistic"] == pytest.approx(anova["F"], rel=1e-9)
        assert ours["effect"] == pytest.approx(anova["ng2"], rel=1e-9)
        wide = means.pivot(index="participant", columns="condition", values="final_distance")
        friedman = stats.friedmanchisquare(wide["mindmeld"], wide["dagger"], wide["bc"])
        ours = _test(summary, "distance", "Friedman", "mindmeld vs dagger vs bc")
        assert ours["statistic"] == pytest.approx(friedman.statistic, rel=1e-9)
        assert ours["p"] == pytest.approx(friedman.pvalue, rel=1e-9)
        t = stats.ttest_rel(wide["mindmeld"], wide["dagger"])
        ours = _test(summary, "distance", "paired t (post hoc)", "mindmeld vs dagger")
        assert ours["statistic"] == pytest.approx(t.statistic, rel=1e-9) and ours["p"] == pytest.approx(
            t.pvalue, rel=1e-9
        )
    surveys = pd.read_parquet(export / "surveys.parquet")
    trust = surveys[surveys["instrument"].str.startswith("jian_trust:")].copy()
    trust["scored"] = np.where(trust["item"].isin(["t1", "t2", "t3", "t4", "t5"]), 8 - trust["value"], trust["value"])
    matrix = trust.pivot_table(index=["participant", "instrument"], columns="item", values="scored")
    ours = _test(summary, "alpha", "Cronbach alpha", "jian_trust/trust")
    assert ours["statistic"] == pytest.approx(pg.cronbach_alpha(matrix)[0], rel=1e-12)
    games = surveys[surveys["instrument"] == "prior_experience"]
    games = games[games["item"].str.startswith("game")].groupby("participant")["value"].mean()
    means_by = means.pivot(index="participant", columns="condition", values="final_distance")
    advantage = (means_by["dagger"] - means_by["mindmeld"]).reindex(games.index)
    direct = stats.spearmanr(games, advantage)
    ours = _test(
        summary, "experience", "prior experience ~ advantage (covariate) (Spearman)", "video_games ~ advantage"
    )
    assert len(games) <= 8  # so the p is exact: the share of all pairings whose |rho| reaches the observed one
    ranks = stats.rankdata(advantage)
    exact = stats.permutation_test(
        (stats.rankdata(games),),
        lambda a, axis: np.abs(stats.pearsonr(a, np.broadcast_to(ranks, a.shape), axis=axis).statistic),
        permutation_type="pairings",
        n_resamples=np.inf,
        alternative="greater",
        vectorized=True,
    )
    assert ours["statistic"] == pytest.approx(direct.statistic, rel=1e-9) and ours["p"] == pytest.approx(exact.pvalue)
    embeddings = pd.read_parquet(export / "embeddings.parquet")
    w0 = embeddings.set_index("participant")["vector"].map(lambda v: v[0])
    participants = pd.read_parquet(export / "participants.parquet").set_index("participant")
    log_gain = participants["true_style"].map(lambda s: np.log(json.loads(s)["gain"]))
    direct = stats.pearsonr(w0.sort_index(), log_gain.sort_index())
    ours = _test(summary, "true_style", "embedding ~ true style", "w_0 ~ log_gain")
    assert ours["statistic"] == pytest.approx(direct.statistic, rel=1e-9) and ours["df"] == len(w0) - 2


def test_rollout_label_quality_is_the_export_s_rollout_ticks(report, study):
    _, summary = report
    ticks = pd.read_parquet(study[1] / "ticks.parquet")
    ticks = ticks[(ticks["kind"] == "rollout") & ticks["condition"].isin(["dagger", "mindmeld"])]
    rows = summary["mindmeld_study"]["rollout_labels"]
    assert len(rows) == 2 * 5 and {r["condition"] for r in rows} == {"dagger", "mindmeld"}
    for row in rows:
        part = ticks[(ticks["condition"] == row["condition"]) & (ticks["iteration"] == row["iteration"])]
        error = part["label"] - part["optimal"]
        assert row["labels"] == len(part) == 6 * (20 + row["iteration"])  # 6 test people, 20 + k ticks each
        assert row["teacher_mae"] == pytest.approx(error.abs().mean(), rel=1e-9)
        assert row["teacher_bias"] == pytest.approx(error.mean(), rel=1e-9)
        if row["condition"] == "dagger":
            assert row["corrected_mae"] is None and row["teacher_bias"] == pytest.approx(40.0, abs=8.0)
        else:  # the fixture's corrections halve the error: bias -60 -> -30
            assert row["corrected_bias"] == pytest.approx(0.5 * row["teacher_bias"], rel=1e-9)
            assert row["teacher_bias"] == pytest.approx(-60.0, abs=8.0)


def test_synthetic_style_is_found(report):
    _, summary = report
    # the fixture's embeddings encode log gain in w_0 and -delay in w_1; the DTW measures recover the true style
    assert _test(summary, "h2", "H2 embedding ~ DTW measure", "w_0 ~ over_under")["statistic"] > 0.8
    assert _test(summary, "h2", "H2 embedding ~ DTW measure", "w_1 ~ delay")["statistic"] < -0.8
    assert _test(summary, "true_style", "DTW measure ~ true style", "delay ~ true delay")["statistic"] > 0.9
    h1 = _test(summary, "h1", "H1 label improvement", "test")
    assert h1["effect"] == pytest.approx(1 - 0.4, abs=1e-9)  # corrected = o + 0.4 (a - o): MAE falls to 40 %


@pytest.mark.slow
def test_bad_input_is_a_message_in_the_report_not_a_traceback(tmp_path, capsys):
    store = write_study(tmp_path / "study.db", seed=2, n_test=5, conditions=("mindmeld", "dagger"), surveys=True,
                        no_evaluations=("p04",), half_surveys=("p05",))  # fmt: skip
    store.close()
    summary = _run_report(tmp_path, tmp_path / "out", capsys)
    markdown = (tmp_path / "out" / "report.md").read_text()
    assert "> **Could not run:** condition bc has no evaluations" in markdown
    assert "test participant(s) p04 have no evaluations" in markdown
    assert "incomplete response set(s) left out" in markdown
    assert set(summary["mindmeld_study"]["conditions"]) == {"mindmeld", "dagger"}
    assert _test(summary, "distance", "repeated-measures ANOVA", "mindmeld vs dagger")["n"] == 4


def test_too_few_participants_and_no_surveys(tmp_path, capsys):
    store = write_study(tmp_path / "study.db", seed=3, n_test=2, n_calibration=1, iterations=3, tasks=1)
    store.close()
    summary = _run_report(tmp_path, tmp_path / "out", capsys)
    markdown = (tmp_path / "out" / "report.md").read_text()
    assert "No survey data in this study (a simulated study has none)" in markdown
    assert not [t for t in summary["mindmeld_study"]["tests"] if t["test"] == "Cronbach alpha"]
    assert "needs at least 4 participants with every level" in markdown
    assert any("repeated-measures ANOVA of final distance" in m for m in summary["mindmeld_study"]["could_not_run"])


def test_a_one_iteration_study_says_what_it_cannot_show_and_lists_every_test_that_could_not_run(tmp_path, capsys):
    # one test participant, one iteration, seed 1: no agent reached the goal (the /tmp/walk study of the issue)
    store = write_study(tmp_path / "study.db", seed=1, n_test=1, n_calibration=4, iterations=1, tasks=1)
    store.close()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["report", str(tmp_path), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())["mindmeld_study"]
    markdown = (tmp_path / "out" / "report.md").read_text()
    listed = summary["could_not_run"]
    # one source: the last section, the JSON and the count on stderr
    section = markdown.split("## What could not run\n", 1)[1]
    assert [line[2:] for line in section.splitlines() if line.startswith("- ")] == listed
    assert f"{len(listed)} part(s) of the analysis could not run" in err
    table_rows = [r for r in _markdown_test_rows(markdown) if "could not run:" in r[-1]]
    assert len(table_rows) == 19  # 16 log-rank, H1 on the test group, both H4 tests
    for test, groups, *_ in table_rows:
        assert sum(m.startswith(f"{test}: {groups}: ") for m in listed) == 1, (test, groups)
    assert len(listed) == 19 + 4  # and the Poisson model, both RM ANOVAs, the questionnaires
    poisson = next(m for m in listed if m.startswith("Poisson regression of goal counts: "))
    assert poisson == (
        "Poisson regression of goal counts: no condition reached the goal (0 goals under each of mindmeld, dagger, "
        "bc): every rate is 0, so every rate ratio is 0/0, undefined"
    )
    # nothing read past the data: the paper's iteration 7 and 9 are not observed in a 1-iteration study
    assert "| P(goal once) of MIND MELD after iteration 7 | 100 % | - (not observed: the study ran 1 iteration) |" in (
        markdown
    )
    assert not re.search(r"\| P\(goal .*\| 0\.0 %", markdown)  # was 0.0 %, carried past iteration 1
    assert {e["probability"] for e in summary["goal_probability"]} == {None}
    assert {e["observed_to"] for e in summary["goal_probability"]} == {1}
    row = next(r for r in summary["paper_comparison"] if r["result"] == "P(goal 3x) of BC after iteration 9")
    assert row["this_run"] == "- (not observed: the study ran 1 iteration)"
    # one participant: Table I's distance row says why, the summary row has no SD
    distance = next(line for line in markdown.splitlines() if line.startswith("| distance |"))
    assert distance.count("too few participants (1; the test needs 4)") == 3 and "no data" not in distance
    assert re.search(r"\| mean final distance, mindmeld \| M = 20.4, SD = 5.58 \| M = [\d.]+, SD = - \|", markdown)
    # whole numbers are JSON integers
    h1 = _test({"mindmeld_study": summary}, "h1", "H1 label improvement", "calibration")
    assert h1["df"] == 3 and isinstance(h1["df"], int) and h1["n"] == 4 and isinstance(h1["n"], int)


def test_cli_mistakes_are_one_line_and_status_2(tmp_path, capsys):
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mindmeld-lfd: error: ") and "has no study.db" in err and err.count("\n") == 1
    (tmp_path / "file").write_text("x")
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "file")]) == 2
    assert "is a file" in capsys.readouterr().err


def test_fig4_curves_are_one_minus_kaplan_meier(study):
    from mindmeld_lfd.analysis.survival import goal_curves

    trials = pd.read_parquet(study[1] / "trials.parquet")
    curves = goal_curves(trials)
    for k in (1, 3):
        events = _goal_events(trials, k)
        rows = events[events["condition"] == "mindmeld"]
        fitted = SurvfuncRight(rows["duration"].to_numpy(), rows["event"].to_numpy())
        ours = curves[(curves["k"] == k) & (curves["condition"] == "mindmeld")].set_index("iteration")["probability"]
        np.testing.assert_allclose(ours.loc[fitted.surv_times], 1 - fitted.surv_prob, atol=1e-12)
        assert ours.iloc[0] == 0.0
        assert ours.is_monotonic_increasing


ORACLE_GOAL_PROBABILITY = 0.85


def _record_oracle_dagger(store, study: str, name: str, iterations: int = 5) -> None:
    """oracle-DAgger's evaluations of test participant ``name`` (own generator: the other draws stay as they were)."""
    from synthetic_store import _trial

    rng = np.random.default_rng([7, int(name[1:])])
    for iteration in range(1, iterations + 1):
        goal = bool(rng.random() < ORACLE_GOAL_PROBABILITY)
        distance = 0.5 if goal else max(3.0 + rng.normal(0, 1.0), 0.1)
        store.record_trial(study, _trial(name, "evaluation", "oracle", iteration, "test", goal=goal, distance=distance))


@pytest.fixture(scope="module")
def oracle_study(tmp_path_factory):
    """The ``study`` fixture's store (seed 1, surveys) with oracle-DAgger run after each test participant's three
    conditions, as ``simulate mindmeld-study`` does unless ``--no-oracle-dagger``."""
    from mindmeld_lfd.store import StudyStore

    folder = tmp_path_factory.mktemp("oracle_study")
    mark_complete = StudyStore.mark_complete

    def with_oracle(self, study, name):
        if self.participants(study).set_index("participant").loc[name, "group"] == "test":
            _record_oracle_dagger(self, study, name)
        return mark_complete(self, study, name)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(StudyStore, "mark_complete", with_oracle)
        return _exported_study(folder)


@pytest.fixture(scope="module")
def oracle_report(oracle_study, tmp_path_factory):
    return _report(oracle_study[0], tmp_path_factory.mktemp("oracle_report"))


def _markdown_row(markdown: str, first: str, *cells: str) -> list[list[str]]:
    """The table rows of ``markdown`` whose cells start with ``first, *cells``."""
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in markdown.splitlines() if line.startswith("| ")]
    return [r for r in rows if r[: 1 + len(cells)] == [first, *cells]]


def test_oracle_dagger_is_the_upper_bound_row_of_the_per_condition_tables_and_json(oracle_report, oracle_study):
    out, summary = oracle_report
    trials = pd.read_parquet(oracle_study[1] / "trials.parquet")
    oracle = trials[trials["condition"] == "oracle"]  # trials.parquet: the evaluations
    assert len(oracle) == 30  # 6 test participants x 5 iterations
    per_person = oracle.groupby("participant")["final_distance"].mean()
    entry = summary["mindmeld_study"]["conditions"]["oracle"]
    assert entry == {
        "participants": 6,
        "evaluations": 30,
        "goals_reached": int(oracle["goal_reached"].sum()),
        "mean_distance": pytest.approx(per_person.mean(), rel=1e-12),
        "sd_distance": pytest.approx(per_person.std(ddof=1), rel=1e-12),
        "upper_bound": True,
    }
    assert list(summary["mindmeld_study"]["conditions"]) == ["mindmeld", "dagger", "bc", "oracle"]
    for name in ("mindmeld", "dagger", "bc"):
        assert "upper_bound" not in summary["mindmeld_study"]["conditions"][name]
    markdown = (out / "report.md").read_text()
    label = "oracle (upper bound)"
    # the Study table: participants, evaluations, goals, mean final distance over the evaluations, last iteration
    assert _markdown_row(markdown, label, "6", "30") == [
        [label, "6", "30", str(int(oracle["goal_reached"].sum())), number(oracle["final_distance"].mean()), "5"]
    ]
    # the distance table (Table I / Fig. 5): M and SD over participants of their mean final distance
    assert _markdown_row(markdown, label, number(per_person.mean())) == [
        [label, number(per_person.mean()), number(per_person.std(ddof=1)), "6"]
    ]
    # the Kaplan-Meier table: every agent evaluated to iteration 5, so P at the last iteration = share with >= k goals
    goals = oracle.groupby("participant")["goal_reached"].sum()
    for k in (1, 2, 3, 4):
        (row,) = _markdown_row(markdown, str(k), label)
        assert row[2] == number((goals >= k).mean()) and row[4] == "6"
    assert "left out of every test (log-rank, Poisson GEE, RM ANOVA, Table I)" in markdown
    assert markdown.count("Grey dashed: oracle-DAgger, the upper bound (not in the tests).") == 2  # Figs. 4 and 5


def test_oracle_trials_leave_every_test_and_the_paper_comparison_unchanged(report, oracle_report):
    base, ours = report[1]["mindmeld_study"], oracle_report[1]["mindmeld_study"]
    assert len(ours["tests"]) == len(base["tests"]) > 60
    assert ours["tests"] == base["tests"]  # bit for bit: no oracle row, and every p as without it
    for record in ours["tests"]:
        assert "oracle" not in record["groups"]
    logrank = _test(oracle_report[1], "logrank", "log-rank, goal reached 1x", "mindmeld vs dagger vs bc")
    assert logrank["p"] == _test(report[1], "logrank", "log-rank, goal reached 1x", "mindmeld vs dagger vs bc")["p"]
    for key in ("goal_probability", "paper_comparison", "could_not_run", "rollout_labels"):
        assert ours[key] == base[key], key
    assert {c: ours["conditions"][c] for c in ("mindmeld", "dagger", "bc")} == base["conditions"]


def test_a_study_without_oracle_dagger_reports_exactly_what_it_did(report, oracle_report):
    base_out, base = report
    markdown = (base_out / "report.md").read_text()
    assert "oracle" not in markdown.lower() and "upper bound" not in markdown
    assert "oracle" not in (base_out / "report.html").read_text().lower()
    assert list(base["mindmeld_study"]["conditions"]) == ["mindmeld", "dagger", "bc"]
    # the oracle study's report less its oracle lines is the same report, line for line
    ours = (oracle_report[0] / "report.md").read_text()
    ours = ours.replace(" Grey dashed: oracle-DAgger, the upper bound (not in the tests).", "")
    ours = ours.replace(str(oracle_report[0].parent), str(base_out.parent))  # the command in "Made by"
    kept = [line for line in ours.splitlines() if "oracle (upper bound)" not in line]
    made_by = re.compile(r"Made by: .*\*$")
    assert [made_by.sub("", line) for line in kept if line] == [
        made_by.sub("", line) for line in markdown.splitlines() if line
    ]
