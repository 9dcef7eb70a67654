"""Poisson regression of how often each agent reached the goal (MIND MELD Sec. VI: "2.1x DAgger, 2.6x BC").

Conditions are within subjects, so the counts of one participant are not independent: the
model is a Poisson GEE (statsmodels) with the participant as the cluster and an exchangeable
working correlation, robust (sandwich) standard errors, and ``log(evaluations)`` as the
offset so that a participant with fewer evaluations counts as a lower exposure. Pairwise
rate ratios ``exp(beta_a - beta_b)`` come with Wald CIs and Holm-adjusted p values.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import stats

from mindmeld_lfd.analysis.results import holm, require_conditions, result_frame, result_row
from mindmeld_lfd.errors import AnalysisError


def goal_counts(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per (participant, condition): ``goals`` (evaluations that reached the goal), ``evaluations``."""
    grouped = trials.groupby(["participant", "condition"], sort=True)
    return pd.DataFrame(
        {
            "goals": grouped["goal_reached"].sum().astype(int),
            "evaluations": grouped["goal_reached"].size().astype(int),
        }
    ).reset_index()


def fit_poisson_gee(
    data: pd.DataFrame, count: str, group: str, cluster: str, *, levels=None, covariates=(), exposure=None
):
    """Fit ``count ~ group (+ covariates)`` as a Poisson GEE clustered by ``cluster`` (exchangeable).

    ``levels`` orders the group's levels (the first is the reference; default: sorted). Returns
    the fitted statsmodels result and the level names of the indicator columns, in order.
    """
    levels = list(levels) if levels is not None else sorted(data[group].unique())
    if len(levels) < 2:
        raise AnalysisError(f"a Poisson regression by {group} needs at least two levels, got {levels}")
    columns = {"intercept": np.ones(len(data))}
    for level in levels[1:]:
        columns[f"{group}[{level}]"] = (data[group] == level).to_numpy(dtype=float)
    for name in covariates:
        columns[name] = data[name].to_numpy(dtype=float)
    exog = pd.DataFrame(columns, index=data.index)
    offset = None if exposure is None else np.log(data[exposure].to_numpy(dtype=float))
    model = sm.GEE(
        data[count].to_numpy(dtype=float),
        exog,
        groups=data[cluster].to_numpy(),
        family=sm.families.Poisson(),
        cov_struct=sm.cov_struct.Exchangeable(),
        offset=offset,
    )
    return model.fit(), levels


def rate_ratio_tests(result, levels: list[str], *, n: int, group: str = "group") -> pd.DataFrame:
    """The overall Wald test of the group's indicators and each pairwise rate ratio (Holm over the pairs)."""
    params = np.asarray(result.params)
    cov = np.asarray(result.cov_params())
    k = len(levels) - 1
    restriction = np.zeros((k, len(params)))
    restriction[:, 1 : 1 + k] = np.eye(k)
    wald = result.wald_test(restriction, scalar=True)
    rows = [
        result_row(
            "Poisson GEE (Wald)",
            " vs ".join(levels),
            float(np.squeeze(wald.statistic)),
            k,
            float(wald.pvalue),
            n=n,
            note="participant as cluster, exchangeable, robust SE",
        )
    ]
    z_crit = stats.norm.ppf(0.975)
    pairs = []
    for a, b in combinations(levels, 2):
        contrast = np.zeros(len(params))
        for level, sign in ((a, 1.0), (b, -1.0)):
            index = levels.index(level)
            if index:  # the reference level is the intercept: no indicator
                contrast[index] = sign
        estimate = float(contrast @ params)
        se = float(np.sqrt(contrast @ cov @ contrast))
        z = estimate / se
        pairs.append(
            result_row(
                "Poisson GEE rate ratio",
                f"{a} vs {b}",
                z,
                None,
                2 * stats.norm.sf(abs(z)),
                effect_size=np.exp(estimate),
                effect_size_name="rate ratio",
                ci_low=np.exp(estimate - z_crit * se),
                ci_high=np.exp(estimate + z_crit * se),
                n=n,
                note=f"log rate ratio {estimate:.6g} (SE {se:.6g}), z statistic",
            )
        )
    return result_frame(rows + holm(pairs))


def _zero_rate_reason(never: list[str], conditions: list[str]) -> str:
    """Why the rate ratios cannot be estimated when the conditions ``never`` reached the goal at all."""
    if len(never) == len(conditions):
        return (
            f"no condition reached the goal (0 goals under each of {', '.join(never)}): every rate is 0, so every "
            "rate ratio is 0/0, undefined"
        )
    reached = ", ".join(c for c in conditions if c not in never)
    if len(never) == 1:
        return (
            f"condition {never[0]} never reached the goal (0 goals): its rate is 0, so each rate ratio of it with "
            f"{reached} is 0 or infinite, which the model cannot estimate"
        )
    return (
        f"conditions {', '.join(never)} never reached the goal (0 goals each): their rates are 0, so each rate ratio "
        f"of one of them with {reached} is 0 or infinite, which the model cannot estimate, and each between two of "
        "them is 0/0, undefined"
    )


def goal_count_regression(trials: pd.DataFrame) -> pd.DataFrame:
    """How often each condition's agent reached the goal: Poisson GEE and pairwise rate ratios (MIND MELD first)."""
    conditions = require_conditions(trials, "the Poisson regression of goal counts")
    counts = goal_counts(trials[trials["condition"].isin(conditions)])
    totals = counts.groupby("condition")["goals"].sum()
    never = [c for c in conditions if totals.get(c, 0) == 0]
    if never:
        raise AnalysisError(_zero_rate_reason(never, conditions))
    result, levels = fit_poisson_gee(
        counts, "goals", "condition", "participant", levels=conditions, exposure="evaluations"
    )
    return rate_ratio_tests(result, levels, n=counts["participant"].nunique(), group="condition")
