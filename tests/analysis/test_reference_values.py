"""Each statistical function of analysis/ on a reference data set a library ships, against its published output.

Sources (the printed digits set the tolerance: half a unit of the last digit printed; 1e-6 or
tighter where the source prints that many):

* Kaplan-Meier: scipy.stats.ecdf docs, fanbelt example (Meeker & Escobar p. 91), exact fractions; and
  SAS PROC LIFETEST on Klein & Moeschberger's bone-marrow data (statsmodels ships both: bmt.csv,
  bmt_results.csv), survival to 5 digits.
* log-rank: R survival::survdiff on the same bmt data, AML low vs high risk: 13.44556 (quoted in
  statsmodels' tests); all three groups: chi2 = 13.8 on 2 df, p = .001.
* Poisson GEE: statsmodels docs (gee.html), MASS epil, exchangeable: coefficients to 4 decimals.
* RM ANOVA: pingouin.rm_anova docs, rm_anova_wide: F 5.200652, p 0.006557, ng2 0.346392, eps 0.694329.
* Mauchly: pingouin.sphericity docs: W 0.21, chi2 4.677, p 0.096.
* Friedman: pingouin.friedman docs: Q 2.0, p 0.367879, W 0.083333.
* Post hoc paired t: pingouin.pairwise_tests docs, mixed_anova by Time.
* Pearson: scipy.stats.pearsonr docs: r -0.828503883588428, p 0.021280260007523286.
* Cronbach alpha: pingouin.cronbach_alpha docs (R psych::alpha, complete.obs): 0.8016949152542373.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pingouin as pg
import pytest
import statsmodels
from scipy import stats

from mindmeld_lfd.analysis.correlation import correlation
from mindmeld_lfd.analysis.counts import fit_poisson_gee, rate_ratio_tests
from mindmeld_lfd.analysis.questionnaires import cronbach_alpha
from mindmeld_lfd.analysis.repeated import repeated_measures
from mindmeld_lfd.analysis.results import RESULT_COLUMNS
from mindmeld_lfd.analysis.survival import kaplan_meier, logrank_tests


def _row(frame: pd.DataFrame, test: str, groups: str | None = None) -> pd.Series:
    rows = frame[(frame["test"] == test) & ((frame["groups"] == groups) if groups else True)]
    assert len(rows) == 1, (test, groups, frame[["test", "groups"]])
    return rows.iloc[0]


def test_kaplan_meier_fanbelts_match_scipy_docs():
    broken, unbroken = [77, 47, 81, 56, 80], [62, 60, 43, 71, 37]
    curve = kaplan_meier(broken + unbroken, [1] * 5 + [0] * 5)
    times = [37.0, 43.0, 47.0, 56.0, 60.0, 62.0, 71.0, 77.0, 80.0, 81.0]
    published = [1.0, 1.0, 0.875, 0.75, 0.75, 0.75, 0.75, 0.5, 0.25, 0.0]
    survival = curve.set_index("time").loc[times, "survival"].to_numpy()
    np.testing.assert_allclose(survival, published, atol=1e-12)
    assert (curve["ci_low"] <= curve["survival"] + 1e-12).all() and (
        curve["survival"] <= curve["ci_high"] + 1e-12
    ).all()


def _statsmodels_results(name: str) -> pd.DataFrame:
    return pd.read_csv(os.path.join(os.path.dirname(statsmodels.__file__), "duration", "tests", "results", name))


def test_kaplan_meier_bone_marrow_matches_sas():
    bmt = _statsmodels_results("bmt.csv")
    everyone = bmt[bmt["Group"] == "ALL"]
    sas = _statsmodels_results("bmt_results.csv")
    curve = kaplan_meier(everyone["T"], everyone["Status"]).set_index("time")
    np.testing.assert_allclose(curve.loc[sas["t"].to_numpy(dtype=float), "survival"], sas["s"], atol=5e-6)


def test_logrank_bone_marrow_matches_r_and_scipy():
    bmt = _statsmodels_results("bmt.csv")
    frame = logrank_tests(bmt["T"], bmt["Status"], bmt["Group"])
    assert list(frame.columns) == list(RESULT_COLUMNS)
    overall = _row(frame, "log-rank")
    assert overall["df"] == 2 and round(overall["statistic"], 1) == 13.8 and round(overall["p"], 3) == 0.001
    pair = _row(frame, "log-rank (pairwise)", "AML-Low Risk vs AML-High Risk")
    assert abs(pair["statistic"] - 13.44556) <= 5e-6 and pair["df"] == 1
    low, high = (bmt[bmt["Group"] == g] for g in ("AML-Low Risk", "AML-High Risk"))
    scipy_result = stats.logrank(
        stats.CensoredData.right_censored(low["T"], 1 - low["Status"]),
        stats.CensoredData.right_censored(high["T"], 1 - high["Status"]),
    )
    assert pair["statistic"] == pytest.approx(float(scipy_result.statistic) ** 2, rel=1e-9)
    assert pair["p"] == pytest.approx(float(scipy_result.pvalue), rel=1e-9)
    assert (frame["p_adjusted"] >= frame["p"]).all()  # Holm over the three pairs


def test_poisson_gee_epil_matches_statsmodels_docs():
    epil = pd.read_csv(os.path.join(os.path.dirname(statsmodels.__file__), "genmod", "tests", "results", "epil.csv"))
    result, levels = fit_poisson_gee(epil, "y", "trt", "subject", covariates=("age", "base"))
    assert levels == ["placebo", "progabide"]
    params = dict(zip(result.model.exog_names, result.params))
    bse = dict(zip(result.model.exog_names, result.bse))
    published = {"intercept": 0.5730, "trt[progabide]": -0.1519, "age": 0.0223, "base": 0.0226}
    for name, value in published.items():
        assert abs(params[name] - value) <= 5e-5, name
    for name, value in {"intercept": 0.361, "trt[progabide]": 0.171, "age": 0.011, "base": 0.001}.items():
        assert abs(bse[name] - value) <= 5e-4, name
    frame = rate_ratio_tests(result, levels, n=59)
    rr = _row(frame, "Poisson GEE rate ratio", "placebo vs progabide")
    assert np.log(rr["effect_size"]) == pytest.approx(-params["trt[progabide]"], abs=1e-12)
    assert rr["ci_low"] < rr["effect_size"] < rr["ci_high"]
    wald = _row(frame, "Poisson GEE (Wald)")
    assert wald["statistic"] == pytest.approx(rr["statistic"] ** 2, rel=1e-9)  # one indicator: Wald chi2 = z^2


def test_rm_anova_matches_pingouin_docs():
    wide = pg.read_dataset("rm_anova_wide")
    long = wide.reset_index().melt(id_vars="index", var_name="time", value_name="score")
    frame = repeated_measures(long, "score", "time", "index", list(wide.columns))
    anova = _row(frame, "repeated-measures ANOVA")
    assert (anova["df"], anova["df2"]) == (3, 24)
    assert abs(anova["statistic"] - 5.200652) <= 5e-7
    assert abs(anova["p"] - 0.006557) <= 5e-7  # sphericity holds, so the uncorrected p
    assert abs(anova["effect_size"] - 0.346392) <= 5e-7
    assert "sphericity holds" in anova["note"]
    # subjects with a missing time point are left out listwise, as pingouin does (9 of 12 remain: df2 = 8 * 3)
    assert frame.attrs["dropped"] == sorted(wide.index[wide.isna().any(axis=1)]) and len(frame.attrs["dropped"]) == 3


def test_mauchly_and_friedman_match_pingouin_docs():
    data = pd.DataFrame(
        {"A": [2.2, 3.1, 4.3, 4.1, 7.2], "B": [1.1, 2.5, 4.1, 5.2, 6.4], "C": [8.2, 4.5, 3.4, 6.2, 7.2]}
    )
    long = data.reset_index().melt(id_vars="index", var_name="level", value_name="y")
    mauchly = _row(repeated_measures(long, "y", "level", "index", ["A", "B", "C"]), "Mauchly sphericity")
    assert abs(mauchly["statistic"] - 0.21) <= 5e-3 and mauchly["df"] == 2 and abs(mauchly["p"] - 0.096) <= 5e-4
    assert abs(float(mauchly["note"].split("chi2 = ")[1]) - 4.677) <= 5e-4
    wine = pd.DataFrame(
        {
            "white": [10, 8, 7, 9, 7, 4, 5, 6, 5, 10, 4, 7],
            "red": [7, 5, 8, 6, 5, 7, 9, 6, 4, 6, 7, 3],
            "rose": [8, 5, 6, 4, 7, 5, 3, 7, 6, 4, 4, 3],
        }
    )
    long = wine.reset_index().melt(id_vars="index", var_name="wine", value_name="score")
    friedman = _row(repeated_measures(long, "score", "wine", "index", ["white", "red", "rose"]), "Friedman")
    assert abs(friedman["statistic"] - 2.0) <= 1e-9 and friedman["df"] == 2
    assert abs(friedman["p"] - 0.367879) <= 5e-7 and abs(friedman["effect_size"] - 0.083333) <= 5e-7


def test_paired_post_hoc_matches_pingouin_docs():
    data = pg.read_dataset("mixed_anova")
    frame = repeated_measures(data, "Scores", "Time", "Subject", ["August", "January", "June"])
    published = {  # T, p_unc, hedges
        "August vs January": (-1.740, 0.087, -0.328),
        "August vs June": (-2.743, 0.008, -0.483),
        "January vs June": (-1.024, 0.310, -0.170),
    }
    for groups, (t, p, g) in published.items():
        row = _row(frame, "paired t (post hoc)", groups)
        assert abs(row["statistic"] - t) <= 5e-4 and abs(row["p"] - p) <= 5e-4 and abs(row["effect_size"] - g) <= 5e-4
        assert row["df"] == 59
    posthoc = frame[frame["test"] == "paired t (post hoc)"]
    holm = pg.pairwise_tests(data=data, dv="Scores", within="Time", subject="Subject", padjust="holm")
    np.testing.assert_allclose(np.sort(posthoc["p_adjusted"]), np.sort(holm["p_corr"]), rtol=1e-9)


def test_pearson_matches_scipy_docs():
    row = correlation([1, 2, 3, 4, 5, 6, 7], [10, 9, 2.5, 6, 4, 3, 2])
    assert abs(row["statistic"] - (-0.828503883588428)) <= 1e-12
    assert abs(row["p"] - 0.021280260007523286) <= 1e-12
    assert row["df"] == 5 and row["ci_low"] < row["statistic"] < row["ci_high"]


def test_spearman_p_is_exact_for_few_people_and_scipys_above():
    """rho = 1 of 5 people: scipy's t approximation says p = 1.4e-24; the permutation null says 2 of the 120
    orderings reach |rho| = 1."""
    row = correlation([1, 2, 3, 4, 5], [2, 4, 6, 8, 11], method="spearman")
    assert row["statistic"] == pytest.approx(1.0) and row["p"] == pytest.approx(2 / 120, abs=1e-15) and row["n"] == 5
    x = [0.3, 1.2, 1.2, -0.7, 2.2, 0.1, 0.9]  # ties: average ranks in both
    y = [1.0, 0.2, 2.5, -1.1, 1.9, 0.4, 0.4]
    exact = stats.permutation_test(  # every one of the 7! pairings; p = share with |rho| at least the observed
        (x,),
        lambda a: abs(stats.spearmanr(a, y).statistic),
        permutation_type="pairings",
        n_resamples=np.inf,
        alternative="greater",
    )
    assert correlation(x, y, method="spearman")["p"] == pytest.approx(exact.pvalue, abs=1e-12)
    x9 = np.arange(9.0)
    y9 = np.array([0.5, 2, 1, 4, 3, 6, 8, 5, 7])
    assert correlation(x9, y9, method="spearman")["p"] == stats.spearmanr(x9, y9).pvalue


def test_cronbach_alpha_matches_pingouin_docs_listwise():
    alpha, ci = cronbach_alpha(pg.read_dataset("cronbach_wide_missing"))
    assert abs(alpha - 0.8016949152542373) <= 1e-12
    assert ci == pytest.approx((0.581, 0.933), abs=5e-4)


def test_repeated_measures_needs_four_participants_and_says_so():
    """Three complete participants are refused with a clear message (pingouin's Shapiro-Wilk needs > 3)."""
    from mindmeld_lfd.errors import AnalysisError

    long = pd.DataFrame(
        {"p": [1, 1, 2, 2, 3, 3, 4, 4], "c": ["a", "b"] * 4, "y": [1.0, 2.0, 2.0, 3.5, 4.0, 4.0, 3.0, 5.0]}
    )
    with pytest.raises(AnalysisError, match="at least 4 participants with every level"):
        repeated_measures(long[long["p"] < 4], "y", "c", "p", ["a", "b"])
    frame = repeated_measures(long, "y", "c", "p", ["a", "b"])
    anova = frame[frame["test"] == "repeated-measures ANOVA"].iloc[0]
    t = stats.ttest_rel(long[long.c == "b"].y, long[long.c == "a"].y)
    assert anova["statistic"] == pytest.approx(t.statistic**2, rel=1e-9)
    assert anova["p"] == pytest.approx(t.pvalue, rel=1e-9)


def test_a_correlation_of_too_few_pairs_names_its_test_and_groups_once():
    from mindmeld_lfd.errors import AnalysisError

    with pytest.raises(
        AnalysisError, match=r"^H4 DTW measure ~ advantage \(delay ~ advantage\) needs at least 3 pairs"
    ):
        correlation([1, 2], [1, 2], test="H4 DTW measure ~ advantage", groups="delay ~ advantage")
