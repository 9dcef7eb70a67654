"""The power of the Reciprocal design: Wilson intervals, the paper's findings counted, replications seeded and resumed."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from test_reciprocal_study import CLEAN, TASKS

from mindmeld_lfd.analysis.reciprocal import delta_epsilon, delta_epsilon_anova
from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.study.reciprocal_power import (
    REPLICATION_COLUMNS,
    _friedman_rows,
    power_table,
    replication_tests,
    simulate_power,
    wilson_interval,
)
from mindmeld_lfd.study.reciprocal_study import ReciprocalStudyConfig, simulate_reciprocal_study
from mindmeld_lfd.teachers.learning import LearnerDistribution

CONFIG = ReciprocalStudyConfig(
    participants=12,
    rounds=2,
    seed=5,
    population=CLEAN,
    learners=LearnerDistribution(compliance_low=0.9, delay_drift=0.0),
    measure_style=False,
)


def test_wilson_interval_matches_the_textbook_values():
    # Newcombe (1998), Table I: 81/263 -> 0.2553-0.3662; 0/10 -> 0-0.2775; 8/10 -> 0.4902-0.9433
    assert wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=5e-5)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=5e-5)
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=5e-5)
    assert np.isnan(wilson_interval(0, 0)[0])


def _rows(test, ps, effects):
    return pd.DataFrame(
        [
            {
                "participants": 27,
                "replication": r,
                "seed": r,
                "dimension": "over_under",
                "test": test,
                "p": p,
                "effect": e,
            }
            for r, (p, e) in enumerate(zip(ps, effects, strict=True))
        ],
        columns=list(REPLICATION_COLUMNS),
    )


def test_power_counts_significance_in_the_papers_direction_and_a_null_as_not_significant():
    ps = [0.01, 0.02, 0.04, 0.2, 0.03, 0.001, 0.5, 0.049, 0.051, 0.01]
    effects = [0.3, 0.2, 0.1, 0.4, -0.2, 0.5, 0.1, 0.2, 0.3, -0.1]  # two significant ones point the wrong way
    frame = pd.concat(
        [
            _rows("tukey cooperative vs none", ps, effects),
            _rows("tukey adversarial vs none", ps, [-e for e in effects]),
            _rows("rm-anova none", ps, effects),
        ]
    )
    table = power_table(frame, alpha=0.05).set_index("test")
    # significant and positive: 0.01, 0.02, 0.04, 0.001, 0.049 -> 5 of 10
    assert table.loc["tukey cooperative vs none", "as_paper"] == pytest.approx(0.5)
    assert table.loc["tukey adversarial vs none", "as_paper"] == pytest.approx(0.5)  # the paper's sign is negative
    assert (table.loc["tukey cooperative vs none", ["low", "high"]].to_numpy() == wilson_interval(5, 10)).all()
    # the paper found None unchanged: agreement is "not significant", 3 of 10 here
    assert table.loc["rm-anova none", "as_paper"] == pytest.approx(0.3)
    assert table.loc["rm-anova none", "paper"] == "not significant"
    assert table.loc["tukey cooperative vs none", "median_p"] == pytest.approx(np.median(ps))
    assert table.loc["tukey cooperative vs none", "mean_effect"] == pytest.approx(np.mean(effects))
    assert power_table(frame, alpha=0.02).set_index("test").loc["tukey cooperative vs none", "as_paper"] == 0.2
    with pytest.raises(ConfigError, match="--alpha must be between 0 and 1"):
        power_table(frame, alpha=1.5)


def _rounds(seed=0):
    """A study's rounds frame by hand: Cooperative moves toward w*, Adversarial away, None stays."""
    rng = np.random.default_rng(seed)
    rows = []
    for condition, move in (("cooperative", -0.5), ("adversarial", +0.5), ("none", 0.0)):
        for k in range(6):
            first = rng.uniform(0.5, 1.5)
            for round_, eps in ((1, first), (2, first + move + 0.1 * rng.standard_normal())):
                rows.append(
                    {
                        "participant": f"{condition}{k}",
                        "condition": condition,
                        "round": round_,
                        "epsilon_over_under": eps * (-1) ** k,
                        "epsilon_delay": rng.standard_normal(),
                    }
                )
    return pd.DataFrame(rows)


def test_a_replications_tests_are_the_analysis_layers_on_its_rounds():
    rounds = _rounds()
    rows = {r["test"]: r for r in replication_tests(rounds, "over_under")}
    assert set(rows) == {
        "anova",
        "tukey cooperative vs none",
        "tukey adversarial vs none",
        "tukey adversarial vs cooperative",
        "rm-anova cooperative",
        "rm-anova adversarial",
        "rm-anova none",
    }
    tests = delta_epsilon_anova(rounds).set_index("groups")["p"]
    assert rows["anova"]["p"] == tests.iloc[0]
    assert rows["tukey cooperative vs none"]["p"] == tests["delta eps_over_under: cooperative vs none"]
    means = delta_epsilon(rounds).groupby("condition")["delta_epsilon"].mean()
    assert rows["tukey adversarial vs none"]["effect"] == pytest.approx(means["adversarial"] - means["none"])
    assert rows["tukey cooperative vs none"]["effect"] == pytest.approx(0.5, abs=0.1)
    assert rows["rm-anova cooperative"]["effect"] == pytest.approx(-0.5, abs=0.1)  # |eps| falls
    assert rows["rm-anova cooperative"]["p"] < 1e-4 and rows["rm-anova none"]["p"] > 0.05
    # paired t of |eps| round 1 vs 2 in Cooperative: F(1, n-1) = t^2, the same p
    from scipy import stats

    part = rounds[rounds.condition == "cooperative"].assign(m=lambda f: f.epsilon_over_under.abs())
    wide = part.pivot(index="participant", columns="round", values="m")
    assert rows["rm-anova cooperative"]["p"] == pytest.approx(stats.ttest_rel(wide[1], wide[2]).pvalue, rel=1e-9)
    both = {(r["dimension"], r["test"]) for r in replication_tests(rounds, "both")}
    assert len(both) == 14 and ("delay", "tukey cooperative vs none") in both


def _dtw_rounds():
    """Nine people per condition whose DTW magnitude falls for all 9 (Cooperative), grows for 8 of 9
    (Adversarial) and grows for 5 of 9 (None), rounds 1 and 4."""
    rng = np.random.default_rng(3)
    rows = []
    for condition, signs in (
        ("cooperative", [-1] * 9),
        ("adversarial", [+1] * 8 + [-1]),
        ("none", [+1] * 5 + [-1] * 4),
    ):
        for k, sign in enumerate(signs):
            first = rng.uniform(0.5, 1.5)
            for round_, dtw in ((1, first), (4, first + sign * rng.uniform(0.05, 0.4))):
                rows.append(
                    {
                        "participant": f"{condition}{k}",
                        "condition": condition,
                        "round": round_,
                        "epsilon_over_under": rng.standard_normal(),
                        "epsilon_delay": rng.standard_normal(),
                        "dtw_over_under": dtw * (-1) ** k,  # the magnitude is tested, not the sign
                        "dtw_delay": np.nan,
                    }
                )
    return pd.DataFrame(rows)


def test_friedman_of_the_dtw_magnitude_joins_the_family_when_the_rounds_carry_it():
    """The sign patterns of :func:`_dtw_rounds` give Friedman's chi2(1) = 9, 49/9 and 1/9: the paper's p = .0027,
    .0196 and .74 (Appendix)."""
    rounds = _dtw_rounds()
    tests = {r["test"]: r for r in replication_tests(rounds, "over_under")}
    assert tests["friedman cooperative"]["p"] == pytest.approx(0.0027, abs=5e-5)
    assert tests["friedman adversarial"]["p"] == pytest.approx(0.0196, abs=5e-5)
    assert tests["friedman none"]["p"] == pytest.approx(0.74, abs=5e-3)
    magnitude = rounds.assign(m=rounds.dtw_over_under.abs()).pivot(index="participant", columns="round", values="m")
    coop = magnitude.loc[[f"cooperative{k}" for k in range(9)]]
    assert tests["friedman cooperative"]["effect"] == pytest.approx((coop[4] - coop[1]).mean(), rel=1e-12)
    assert tests["friedman cooperative"]["effect"] < 0 < tests["friedman adversarial"]["effect"]
    table = power_table(
        pd.DataFrame(
            [{"participants": 27, "replication": 0, "seed": 0, **t} for t in tests.values()],
            columns=list(REPLICATION_COLUMNS),
        )
    ).set_index("test")
    friedman = ["friedman cooperative", "friedman adversarial", "friedman none"]
    assert table.loc[friedman, "as_paper"].tolist() == [1, 1, 1]
    # without the DTW measures (or with none measured for the dimension) the family is the seven tests above
    assert not any(t["test"].startswith("friedman") for t in replication_tests(rounds, "delay"))
    assert len(replication_tests(rounds.drop(columns=["dtw_over_under", "dtw_delay"]), "over_under")) == 7
    # a condition without a last round's DTW (everyone cut off) gets no p and no effect, the others are unchanged
    cut = rounds[~((rounds.condition == "none") & (rounds["round"] == 4))].copy()
    cut.loc[cut.condition == "none", "dtw_over_under"] = np.nan
    partial = {r["test"]: r for r in _friedman_rows(cut, "over_under")}
    assert np.isnan(partial["friedman none"]["p"]) and np.isnan(partial["friedman none"]["effect"])
    assert partial["friedman cooperative"] == tests["friedman cooperative"]


def test_dtw_measures_are_asked_of_every_replication_and_kept_in_the_folders_config(tmp_path, monkeypatch):
    from mindmeld_lfd.cli import build_parser
    from mindmeld_lfd.study import reciprocal_power as power

    asked = []
    monkeypatch.setattr(power, "simulate_reciprocal_study", lambda *a, **k: asked.append(a[3]) or (_dtw_rounds(), None))
    measured = replace(CONFIG, measure_style=True)
    power.run_power(tmp_path, None, None, TASKS, measured, 2, (12,), progress=False)
    assert [c.measure_style for c in asked] == [True, True]
    stored = pd.read_csv(tmp_path / "replications.csv")
    assert (stored.groupby("replication")["test"].apply(lambda t: t.str.startswith("friedman").sum()) == 3).all()
    assert "friedman cooperative" in (tmp_path / "power.md").read_text()
    with pytest.raises(ConfigError, match="differs in: measure_style"):
        power.run_power(tmp_path, None, None, TASKS, CONFIG, 2, (12,), progress=False)
    base = ["simulate", "reciprocal-power", "--out", "o", "--model", "m", "--tasks", "t"]
    assert build_parser().parse_args([*base, "--dtw"]).dtw and not build_parser().parse_args(base).dtw


@pytest.mark.slow
def test_replication_r_is_the_study_with_seed_plus_r_and_a_resumed_run_redoes_nothing(styled_model, styled_coach):
    calls = []
    frame = simulate_power(
        styled_model, styled_coach, TASKS, CONFIG, 2, (12,), on_replication=calls.append, progress=False
    )
    assert len(calls) == 2 and len(frame) == 2 * 7
    assert sorted(set(frame["seed"])) == [5, 6]
    second, _ = simulate_reciprocal_study(styled_model, styled_coach, TASKS, replace(CONFIG, seed=6))
    expected = {r["test"]: r["p"] for r in replication_tests(second, "over_under")}
    got = frame[frame.replication == 1].set_index("test")["p"]
    assert got.to_dict() == pytest.approx(expected, rel=1e-12)
    assert not frame[frame.replication == 0]["p"].equals(frame[frame.replication == 1]["p"].reset_index(drop=True))
    calls.clear()
    again = simulate_power(
        styled_model, styled_coach, TASKS, CONFIG, 3, (12,), done=frame, on_replication=calls.append, progress=False
    )
    assert len(calls) == 1 and sorted(set(again["replication"])) == [0, 1, 2]
    pd.testing.assert_frame_equal(again[again.replication < 2].reset_index(drop=True), frame)
    with pytest.raises(ConfigError, match="each study size must be >= 12 \\(4 per condition"):
        simulate_power(styled_model, styled_coach, TASKS, CONFIG, 2, (3,), progress=False)
    with pytest.raises(ConfigError, match="--replications must be an integer >= 1"):
        simulate_power(styled_model, styled_coach, TASKS, CONFIG, 0, (12,), progress=False)


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--participants", "27,many"], "--participants '27,many': give study sizes like 27 or 27,54"),
        (["--compliance", "0.5"], "--compliance '0.5': give LOW,HIGH"),
        (["--alpha", "5"], "--alpha must be between 0 and 1"),
    ],
)
def test_power_command_mistakes_are_one_line_and_status_2(tmp_path, capsys, option, message):
    args = ["simulate", "reciprocal-power", "--out", str(tmp_path / "p"), "--tasks", str(tmp_path), "--model"]
    assert main([*args, str(tmp_path / "no_model"), *option]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "p").exists()


@pytest.mark.slow
def test_the_power_folder_is_written_resumed_and_never_mixed_with_another_config(
    tmp_path, styled_model, styled_coach, monkeypatch
):
    from mindmeld_lfd.study import reciprocal_power as power

    out = tmp_path / "power"
    table = power.run_power(out, styled_model, styled_coach, TASKS, CONFIG, 2, (12,), progress=False, command="cmd")
    assert {p.name for p in out.iterdir()} == {
        "config.json",
        "software.json",
        "replications.csv",
        "power.csv",
        "power.md",
        "power.png",
    }
    stored = pd.read_csv(out / "replications.csv")
    assert len(stored) == 14 and list(stored.columns) == list(REPLICATION_COLUMNS)
    pd.testing.assert_frame_equal(pd.read_csv(out / "power.csv"), table, check_dtype=False)
    assert (table["replications"] == 2).all() and "`cmd`" in (out / "power.md").read_text()
    assert f"Software of this run: numpy {np.__version__}, " in (out / "power.md").read_text()
    # a rerun asking for 3 runs only the third study; a cut-off replication leaves the file as it was
    ran = []
    real = power.simulate_reciprocal_study
    monkeypatch.setattr(power, "simulate_reciprocal_study", lambda *a, **k: ran.append(a[3].seed) or real(*a, **k))
    table = power.run_power(out, styled_model, styled_coach, TASKS, CONFIG, 3, (12,), progress=False)
    assert ran == [7] and (table["replications"] == 3).all() and len(pd.read_csv(out / "replications.csv")) == 21

    def cut_off(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(power, "simulate_reciprocal_study", cut_off)
    before = (out / "replications.csv").read_bytes()
    with pytest.raises(KeyboardInterrupt):
        power.run_power(out, styled_model, styled_coach, TASKS, CONFIG, 4, (12,), progress=False)
    assert (out / "replications.csv").read_bytes() == before
    with pytest.raises(
        ConfigError,
        match="another config \\(differs in: learners.compliance_low .*log_gain_step_median \\(stored 0.12, given 0.3\\)\\)",
    ):
        other = replace(CONFIG, learners=LearnerDistribution(log_gain_step_median=0.3))
        power.run_power(out, styled_model, styled_coach, TASKS, other, 2, (12,), progress=False)
    assert (out / "replications.csv").read_bytes() == before
    (out / "replications.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ConfigError, match="replications.csv: not a replications file"):
        power.run_power(out, styled_model, styled_coach, TASKS, CONFIG, 2, (12,), progress=False)


def test_learner_options_reach_the_learning_teachers_of_both_commands():
    from mindmeld_lfd.cli import build_parser
    from mindmeld_lfd.cli.reciprocal import _learners

    for command in ("reciprocal-study", "reciprocal-power"):
        base = ["simulate", command, "--out", "o", "--model", "m", "--tasks", "t"]
        assert _learners(build_parser().parse_args(base)) == LearnerDistribution()
        args = build_parser().parse_args(
            [
                *base,
                "--learner-step",
                "0.3",
                "--delay-step",
                "0.05",
                "--learner-drift",
                "0.08",
                "--compliance",
                "0.2,0.7",
            ]
        )
        assert _learners(args) == replace(
            LearnerDistribution(),
            log_gain_step_median=0.3,
            delay_step_median=0.05,
            log_gain_drift=0.08,
            compliance_low=0.2,
            compliance_high=0.7,
        )
    with pytest.raises(ConfigError, match="--compliance '0.9,0.1': give LOW,HIGH with 0 <= LOW <= HIGH <= 1"):
        _learners(build_parser().parse_args([*base, "--compliance", "0.9,0.1"]))


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--participants", "3"], "--participants: each study size must be >= 12 (4 per condition"),
        (["--participants", "12,3"], "--participants: each study size must be >= 12"),
        (["--replications", "0"], "--replications must be an integer >= 1, got 0"),
        (["--rounds", "1"], "--rounds must be >= 2 (feedback happens between rounds), got 1"),
        (["--alpha", "nan"], "--alpha must be between 0 and 1, got nan"),
        (["--learner-step", "nan"], "--learner-step must be a number in [0, 1]"),
        (["--delay-step", "inf"], "--delay-step must be a number in [0, 1]"),
        (["--learner-drift", "-0.1"], "--learner-drift must be a number in [0, 1] (log gain units per round"),
    ],
)
def test_power_sizes_and_replications_are_refused_before_the_model_is_loaded_or_a_file_written(
    tmp_path, capsys, option, message
):
    out = tmp_path / "pw"
    args = ["simulate", "reciprocal-power", "--out", str(out), "--tasks", str(tmp_path)]
    # the model folder does not exist: the option is refused before it is looked at
    assert main([*args, "--model", str(tmp_path / "no_model"), *option]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_run_power_checks_its_inputs_before_writing_the_folder(tmp_path):
    from mindmeld_lfd.study import reciprocal_power as power

    out = tmp_path / "pw"
    for replications, sizes, alpha, message in (
        (0, (12,), 0.05, "--replications must be an integer >= 1, got 0"),
        (2, (3,), 0.05, "--participants: each study size must be >= 12"),
        (2, (), 0.05, "--participants: each study size must be >= 12"),
        (2, (12,), 1.5, "--alpha must be between 0 and 1, got 1.5"),
    ):
        with pytest.raises(ConfigError, match=re.escape(message)):
            power.run_power(out, None, None, TASKS, CONFIG, replications, sizes, alpha=alpha, progress=False)
        assert not out.exists()  # no config.json or software.json to refuse the corrected rerun
    with pytest.raises(ConfigError, match="needs a ReciprocalStudyConfig, got dict"):
        power.run_power(out, None, None, TASKS, CONFIG.to_dict(), 2, (12,), progress=False)
    assert not out.exists()


def test_a_resume_compares_the_model_and_tasks_themselves_not_how_their_paths_are_spelled(tmp_path, monkeypatch):
    """Another model at the same --model path is refused (it was pooled silently: a walkthrough's replication 3
    came from another model); the same model under another relative spelling resumes. A folder begun before the
    inputs were recorded still compares its paths as given."""
    import json

    from mindmeld_lfd.study import reciprocal_power as power

    monkeypatch.setattr(power, "simulate_reciprocal_study", lambda *a, **k: (_dtw_rounds(), None))
    monkeypatch.chdir(tmp_path)
    model = tmp_path / "model"
    model.mkdir()
    (model / "config.json").write_text('{"k": 1}')
    (model / "weights.pt").write_bytes(b"first")
    measured = replace(CONFIG, measure_style=True)
    out = tmp_path / "power"

    def run(model_dir, replications):
        power.run_power(out, None, None, TASKS, measured, replications, (12,), model_dir=model_dir, progress=False)

    run("model", 1)
    stored = json.loads((out / "config.json").read_text())
    assert stored["model"] == "model" and len(stored["inputs"]["model"]["weights.pt"]) == 64
    run(str(model), 2)  # the same model, spelled absolute: resumes
    assert len(pd.read_csv(out / "replications.csv")["replication"].unique()) == 2
    (model / "weights.pt").write_bytes(b"retrained")
    before = (out / "replications.csv").read_bytes()
    with pytest.raises(ConfigError, match="another config \\(differs in: inputs.model.weights.pt \\(stored '"):
        run("model", 3)
    assert (out / "replications.csv").read_bytes() == before
    stored.pop("inputs")  # as a folder written before the inputs were recorded
    (out / "config.json").write_text(json.dumps(stored))
    with pytest.raises(ConfigError, match="differs in: model \\(stored 'model', given '/"):
        run(str(model), 3)
    run("model", 3)
