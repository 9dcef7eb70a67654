"""A one-way within-subjects comparison done the way MIND MELD Sec. VI reports it, on pingouin.

Assumptions first (the paper: "we first determine if the data complies with parametric test
assumptions"): Shapiro-Wilk normality of each level, Mauchly's sphericity. Then the
repeated-measures ANOVA (Greenhouse-Geisser corrected when sphericity is rejected) with
paired t post-hoc tests, and Friedman's test with Wilcoxon post-hoc tests as the fallback;
both families are returned, ``note`` of the omnibus rows says which one the assumptions
select. Post-hoc p values are Holm-adjusted over the pairs. (The paper names a Tukey post hoc;
Tukey's HSD is a between-subjects procedure in these libraries, so the pairs are paired t
tests with Holm's correction.)
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd
import pingouin as pg

from mindmeld_lfd.analysis.results import MIN_SUBJECTS, holm, result_frame, result_row
from mindmeld_lfd.errors import AnalysisError

ALPHA = 0.05
RELATIVE_TOLERANCE = 1e-9
"""Differences within this fraction of the data's scale (its largest absolute value) are float rounding, not data:
a paired difference that small is 0, and a comparison whose differences are all that small is not run."""
NO_VARIATION = "no variation between {between}: identical values"


class TooFewParticipants(AnalysisError):
    """A test has ``have`` participants with every level and needs ``need``."""

    def __init__(self, message: str, *, have: int, need: int) -> None:
        super().__init__(message)
        self.have = have
        self.need = need


class NoVariation(AnalysisError):
    """Every participant's values are the same under each level (up to float rounding): there is nothing to test."""


def _tolerance(*arrays) -> float:
    """The float-rounding tolerance of the data ``arrays``: :data:`RELATIVE_TOLERANCE` of their largest |value|."""
    scale = max((float(np.nanmax(np.abs(a))) for a in arrays if np.size(a)), default=0.0)
    return RELATIVE_TOLERANCE * scale


def identical(wide: pd.DataFrame) -> bool:
    """Whether every row of ``wide`` (subject x level) holds one value, up to float rounding."""
    values = wide.to_numpy(dtype=float)
    differences = values - values[:, :1]
    return bool(np.all(np.abs(differences) <= _tolerance(values)))


def complete_cases(data: pd.DataFrame, dv: str, within: str, subject: str, levels) -> tuple[pd.DataFrame, list]:
    """``subject x level`` table of ``dv`` (mean over repeats) for subjects with every level; and those dropped."""
    wide = data[data[within].isin(levels)].pivot_table(index=subject, columns=within, values=dv, aggfunc="mean")
    wide = wide.reindex(columns=list(levels))
    dropped = sorted(wide.index[wide.isna().any(axis=1)].tolist())
    return wide.dropna(), dropped


def _assumption_rows(wide: pd.DataFrame) -> tuple[list[dict], bool, bool]:
    rows = []
    normal = True
    for level in wide.columns:
        w, p = pg.normality(wide[level].to_numpy()).iloc[0][["W", "pval"]]
        normal &= bool(p > ALPHA)
        rows.append(result_row("Shapiro-Wilk normality", str(level), w, None, p, n=len(wide)))
    if wide.shape[1] > 2:
        spher = pg.sphericity(wide)
        spherical = bool(spher.pval > ALPHA)
        rows.append(
            result_row(
                "Mauchly sphericity",
                " vs ".join(map(str, wide.columns)),
                spher.W,
                spher.dof,
                spher.pval,
                n=len(wide),
                note=f"chi2 = {float(spher.chi2):.6g}",
            )
        )
    else:
        spherical = True
    return rows, normal, spherical


def _pair_rows(wide: pd.DataFrame, parametric: bool) -> list[dict]:
    rows = []
    for a, b in combinations(wide.columns, 2):
        x, y = wide[a].to_numpy(), wide[b].to_numpy()
        difference = x - y
        mean, se = float(difference.mean()), float(difference.std(ddof=1) / np.sqrt(len(difference)))
        tolerance = _tolerance(x, y)
        if np.all(np.abs(difference) <= tolerance):  # this pair's values are the same: no test, one reason
            rows.append(
                result_row(
                    "paired t (post hoc)" if parametric else "Wilcoxon signed-rank (post hoc)",
                    f"{a} vs {b}",
                    n=len(wide),
                    note=f"mean difference 0; could not run: {NO_VARIATION.format(between=f'{a} and {b}')}",
                )
            )
            continue
        noise = abs(mean) <= tolerance  # a mean difference of float rounding (-2.2e-16) is 0
        mean = 0.0 if noise else mean
        hedges = 0.0 if noise else pg.compute_effsize(x, y, paired=True, eftype="hedges")
        if parametric:
            t = pg.ttest(x, y, paired=True)
            rows.append(
                result_row(
                    "paired t (post hoc)",
                    f"{a} vs {b}",
                    0.0 if noise else t["T"].iloc[0],  # t = mean / SE: 0 with the mean
                    t["dof"].iloc[0],
                    1.0 if noise else t["p_val"].iloc[0],
                    effect_size=hedges,
                    effect_size_name="hedges g",
                    ci_low=mean - 1.959963984540054 * se,
                    ci_high=mean + 1.959963984540054 * se,
                    n=len(wide),
                    note=f"mean difference {mean:.6g} (SE {se:.6g})",
                )
            )
        else:
            w = pg.wilcoxon(x, y)
            rows.append(
                result_row(
                    "Wilcoxon signed-rank (post hoc)",
                    f"{a} vs {b}",
                    w["W_val"].iloc[0],
                    None,
                    w["p_val"].iloc[0],
                    effect_size=hedges,
                    effect_size_name="hedges g",
                    n=len(wide),
                    note=f"mean difference {mean:.6g} (SE {se:.6g})",
                )
            )
    return holm(rows)


def repeated_measures(
    data: pd.DataFrame, dv: str, within: str, subject: str, levels=None, *, what: str = ""
) -> pd.DataFrame:
    """Assumption checks, RM ANOVA, Friedman and both post-hoc families of ``dv`` by ``within`` (see module)."""
    levels = list(levels) if levels is not None else sorted(data[within].unique())
    wide, dropped = complete_cases(data, dv, within, subject, levels)
    label = f" of {what}" if what else ""
    if len(levels) < 2:
        raise AnalysisError(f"the repeated-measures comparison{label} needs at least two levels, got {levels}")
    if len(wide) < MIN_SUBJECTS:
        raise TooFewParticipants(
            f"the repeated-measures comparison{label} needs at least {MIN_SUBJECTS} participants with every level "
            f"({', '.join(map(str, levels))}); {len(wide)} have all",
            have=len(wide),
            need=MIN_SUBJECTS,
        )
    excluded = f"; left out (not every level): {', '.join(map(str, dropped))}" if dropped else ""
    if identical(wide):  # pingouin would print float noise (F = -6.7e-15, Mauchly chi2 = inf): no test, one reason
        between = "conditions" if within == "condition" else f"{within}s"
        raise NoVariation(
            f"the repeated-measures comparison{label}: {NO_VARIATION.format(between=between)} (each of the "
            f"{len(wide)} participants has the same {dv} under {', '.join(map(str, levels))}){excluded}"
        )
    rows, normal, spherical = _assumption_rows(wide)
    long = wide.reset_index().melt(id_vars=subject, var_name=within, value_name=dv)
    anova = pg.rm_anova(long, dv=dv, within=within, subject=subject, correction=True, detailed=False).iloc[0]
    corrected = not spherical and "p_GG_corr" in anova
    p = anova["p_GG_corr"] if corrected else anova["p_unc"]
    choice = "parametric (assumptions hold)" if normal else "Friedman (normality rejected for a level)"
    rows.append(
        result_row(
            "repeated-measures ANOVA",
            " vs ".join(map(str, levels)),
            anova["F"],
            anova["ddof1"],
            p,
            df2=anova["ddof2"],
            effect_size=anova["ng2"],
            effect_size_name="ng2",
            n=len(wide),
            note=(f"Greenhouse-Geisser corrected (eps {float(anova['eps']):.6g})" if corrected else "sphericity holds")
            + f"; selected: {choice}{excluded}",
        )
    )
    friedman = pg.friedman(long, dv=dv, within=within, subject=subject).iloc[0]
    rows.append(
        result_row(
            "Friedman",
            " vs ".join(map(str, levels)),
            friedman["Q"],
            friedman["ddof1"],
            friedman["p_unc"],
            effect_size=friedman["W"],
            effect_size_name="Kendall W",
            n=len(wide),
            note=f"selected: {choice}{excluded}",
        )
    )
    rows += _pair_rows(wide, parametric=True) + _pair_rows(wide, parametric=False)
    frame = result_frame(rows)
    frame.attrs["parametric"] = normal
    frame.attrs["dropped"] = dropped
    return frame
