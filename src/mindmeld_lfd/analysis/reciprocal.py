"""The Reciprocal MIND MELD study's statistics (Reciprocal Sec. V-a, Table II, Appendix), read from the store.

The rounds frame (:func:`rounds_frame`, one row per participant and round) is rebuilt from three
store tables: ``participants`` (the feedback condition, from ``condition_order``), ``events`` (one
``reciprocal_round`` event per round: ``epsilon``, message, DTW measures, true style) and
``embeddings`` (``round i``); a participant that was redone counts with its last run only (the flattening is
the store's :func:`~mindmeld_lfd.store.rounds.rounds_table`, what the export writes as ``rounds.parquet``). On it:

* :func:`epsilon_first_vs_last`: per condition, ``|epsilon|`` at round 1 vs the last round, by
  :func:`~mindmeld_lfd.analysis.repeated.repeated_measures` (Shapiro-Wilk, the repeated-measures ANOVA
  -- with two levels ``F(1, n-1)`` is the paired t's square --, Friedman, both post hoc);
* :func:`delta_epsilon_anova`: ``delta_epsilon = |epsilon_1| - |epsilon_last|`` (positive = moved toward
  ``w*``) across the conditions: one-way ANOVA and Tukey's HSD (pingouin);
* :func:`dtw_friedman`: per condition, Friedman's test of the DTW over/under (or delay) magnitude,
  round 1 vs the last round (the Appendix's ``chi2(1)``);
* :func:`tracking_spearman`: synthetic people only, Spearman between the true change of log gain (delay)
  and the change of signed ``epsilon``: does the re-estimated embedding follow the person?

Each returns a tidy frame (:data:`~mindmeld_lfd.analysis.results.RESULT_COLUMNS`).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pingouin as pg

from mindmeld_lfd.analysis.repeated import TooFewParticipants, repeated_measures
from mindmeld_lfd.analysis.results import MIN_SUBJECTS, result_frame, result_row
from mindmeld_lfd.errors import AnalysisError
from mindmeld_lfd.store.rounds import ROUND_EVENT, rounds_table

CONDITIONS = ("cooperative", "adversarial", "none")
"""The paper's conditions, in its order."""
FROM_STORE = {"cooperative": "cooperative", "adversarial": "adversarial", "no_feedback": "none"}
"""The store's condition name -> the paper's."""
DIMENSIONS = ("over_under", "delay")
MEASURE = {"over_under": "dtw_over_under", "delay": "dtw_delay"}
TRUE_CHANGE = {"over_under": "true_log_gain", "delay": "true_delay"}


def rounds_frame(participants: pd.DataFrame, events: pd.DataFrame, embeddings: pd.DataFrame) -> pd.DataFrame:
    """One row per participant and round: ``participant``, ``condition`` (the paper's name), ``round``, the
    event payload's fields and ``w`` (that round's embedding, when stored): the store's
    :func:`~mindmeld_lfd.store.rounds.rounds_table` (each participant's last run) with the condition added."""
    condition = feedback_conditions(participants)
    frame = rounds_table(events, embeddings)
    for participant in frame["participant"]:
        if participant not in condition:
            raise AnalysisError(
                f"participant {participant!r} has a {ROUND_EVENT} event but no feedback condition "
                f"(condition_order should be one of {', '.join(FROM_STORE)})"
            )
    if frame.empty:
        stale = int((events["kind"] == ROUND_EVENT).sum())
        raise AnalysisError(
            "no participant has finished a round yet"
            if not stale
            else f"no participant's current run has a round yet (the study's {stale} {ROUND_EVENT} events belong "
            "to runs that were reset or redone)"
        )
    frame.insert(1, "condition", [condition[p] for p in frame["participant"]])
    for column in frame.columns:
        if column not in ("participant", "condition", "message", "w"):
            frame[column] = pd.to_numeric(frame[column], errors="coerce")
    return frame


def feedback_conditions(participants: pd.DataFrame) -> dict[str, str]:
    """participant -> the paper's name of its feedback condition (``condition_order``: one of :data:`FROM_STORE`)."""
    condition = {}
    for row in participants.itertuples(index=False):
        order = [c for c in str(row.condition_order).split(",") if c]
        if len(order) == 1 and order[0] in FROM_STORE:
            condition[row.participant] = FROM_STORE[order[0]]
    return condition


def first_and_last(rounds: pd.DataFrame, column: str) -> pd.DataFrame:
    """Per participant: ``condition``, ``first`` and ``last`` value of ``column`` (participants with both)."""
    ordered = rounds.dropna(subset=[column]).sort_values(["participant", "round"])
    grouped = ordered.groupby("participant")
    out = pd.DataFrame(
        {
            "condition": grouped["condition"].first(),
            "first_round": grouped["round"].first(),
            "last_round": grouped["round"].last(),
            "first": grouped[column].first(),
            "last": grouped[column].last(),
        }
    )
    last = int(rounds["round"].max())
    return out[(out["first_round"] == 1) & (out["last_round"] == last)].drop(columns=["first_round", "last_round"])


def delta_epsilon(rounds: pd.DataFrame, dimension: str = "over_under") -> pd.DataFrame:
    """Per participant: ``condition``, ``epsilon_first``, ``epsilon_last`` (magnitudes), ``delta_epsilon`` and
    ``signed_change`` (last minus first signed epsilon)."""
    signed = first_and_last(rounds, f"epsilon_{dimension}")
    out = pd.DataFrame(
        {
            "condition": signed["condition"],
            "epsilon_first": signed["first"].abs(),
            "epsilon_last": signed["last"].abs(),
            "signed_change": signed["last"] - signed["first"],
        }
    )
    out["delta_epsilon"] = out["epsilon_first"] - out["epsilon_last"]
    return out.reset_index()


def present(frame: pd.DataFrame) -> list[str]:
    return [c for c in CONDITIONS if c in set(frame["condition"])]


def _last_round(rounds: pd.DataFrame) -> int:
    return int(rounds["round"].max())


def epsilon_first_vs_last(rounds: pd.DataFrame, dimension: str = "over_under", conditions=None) -> pd.DataFrame:
    """Per condition (default: every one present): ``|epsilon|`` round 1 vs the last round, the repeated-measures
    family (module docstring). Each condition needs at least 4 participants with both rounds."""
    last = _last_round(rounds)
    data = rounds.assign(magnitude=rounds[f"epsilon_{dimension}"].abs())
    data = data[data["round"].isin([1, last])]
    parts = []
    for condition in present(data) if conditions is None else list(conditions):
        part = data[data["condition"] == condition]
        both = int((part.groupby("participant")["round"].nunique() == 2).sum())
        if both < MIN_SUBJECTS:
            raise AnalysisError(
                f"|epsilon_{dimension}| round 1 vs {last} in {condition} needs at least {MIN_SUBJECTS} participants "
                f"with both rounds; {both} have them"
            )
        frame = repeated_measures(
            part, "magnitude", "round", "participant", [1, last], what=f"|epsilon_{dimension}| in {condition}"
        )
        frame["groups"] = f"{condition}: |eps_{dimension}| round " + frame["groups"].str.replace(
            " vs ", " vs round ", regex=False
        )
        parts.append(frame)
    if not parts:
        raise AnalysisError("no condition has participants with rounds 1 and the last")
    return pd.concat(parts, ignore_index=True)


def delta_epsilon_anova(rounds: pd.DataFrame, dimension: str = "over_under") -> pd.DataFrame:
    """One-way ANOVA of ``delta_epsilon`` across conditions, then Tukey's HSD for every pair: every condition with
    participants in ``rounds`` needs :data:`MIN_SUBJECTS` of them with both rounds (round 1 and the last), as the
    repeated-measures test of :func:`epsilon_first_vs_last`."""
    return one_way_anova_tukey(
        delta_epsilon(rounds, dimension), "delta_epsilon", f"delta eps_{dimension}", present(rounds),
        "participants with both rounds",
    )  # fmt: skip


def one_way_anova_tukey(
    data: pd.DataFrame, dv: str, name: str, conditions=None, who: str = "participants with a value"
) -> pd.DataFrame:
    """One-way ANOVA of ``data[dv]`` across ``data["condition"]`` (pingouin), then Tukey's HSD for every pair;
    ``name`` labels the rows' groups. Needs 2 conditions and, in each of ``conditions`` (default: those of
    ``data``), at least :data:`MIN_SUBJECTS` values (``who`` says whose, in the refusal): the repeated-measures
    tests' minimum, so that no test of the report runs on fewer people than another refuses. The refusal is a
    :class:`~mindmeld_lfd.analysis.repeated.TooFewParticipants` naming the first condition short of it (its
    ``condition``)."""
    data = data.dropna(subset=[dv])
    unknown = sorted(set(data["condition"]) - set(CONDITIONS))
    if unknown:  # the store's names (no_feedback) or another study's: the labels below would be wrong
        raise AnalysisError(f"the one-way ANOVA of {name}: conditions {', '.join(map(str, unknown))} are not the "
                            f"paper's ({', '.join(CONDITIONS)}; rounds_frame names them)")  # fmt: skip
    conditions = present(data) if conditions is None else [c for c in CONDITIONS if c in set(conditions)]
    data = data[data["condition"].isin(conditions)]
    counts = data["condition"].value_counts()
    got = ", ".join(f"{int(counts.get(c, 0))} {c}" for c in conditions)
    if len(conditions) < 2:
        raise AnalysisError(f"the one-way ANOVA of {name} needs at least 2 conditions; got {got or 'no participant'}")
    short = [c for c in conditions if int(counts.get(c, 0)) < MIN_SUBJECTS]
    if short:
        have = int(counts.get(short[0], 0))
        error = TooFewParticipants(
            f"the one-way ANOVA of {name} (and its Tukey contrasts) needs at least {MIN_SUBJECTS} {who} in every "
            f"condition; {short[0]} has {have} ({got})",
            have=have,
            need=MIN_SUBJECTS,
        )
        error.condition = short[0]
        raise error
    anova = pg.anova(data, dv=dv, between="condition", detailed=False).iloc[0]
    rows = [
        result_row(
            "one-way ANOVA",
            f"{name}: " + " vs ".join(conditions),
            anova["F"],
            anova["ddof1"],
            anova["p_unc"],
            df2=anova["ddof2"],
            effect_size=anova["np2"],
            effect_size_name="np2",
            n=len(data),
        )
    ]
    tukey = pg.pairwise_tukey(data, dv=dv, between="condition", effsize="hedges")
    for r in tukey.itertuples(index=False):
        rows.append(
            result_row(
                "Tukey HSD (post hoc)",
                f"{name}: {r.A} vs {r.B}",
                r.T,
                None,
                r.p_tukey,
                effect_size=r.hedges,
                effect_size_name="hedges g",
                n=int((data["condition"].isin([r.A, r.B])).sum()),
                note=f"mean difference {r.diff:.6g} (SE {r.se:.6g}); p already family-wise (Tukey)",
            )
        )
    return result_frame(rows)


def dtw_friedman(rounds: pd.DataFrame, dimension: str = "over_under") -> pd.DataFrame:
    """Per condition: Friedman's test of ``|DTW measure|`` round 1 vs the last round (Kendall's W beside it)."""
    column = MEASURE[dimension]
    if rounds[column].isna().all():
        raise AnalysisError(f"no {column} in the rounds (the study ran without measuring the DTW style)")
    last = _last_round(rounds)
    data = rounds[rounds["round"].isin([1, last])].assign(magnitude=rounds[column].abs()).dropna(subset=["magnitude"])
    rows = []
    for condition in present(data):
        part = data[data["condition"] == condition]
        complete = part.groupby("participant")["round"].nunique()
        part = part[part["participant"].isin(complete.index[complete == 2])]
        if part["participant"].nunique() < 2:
            continue
        result = pg.friedman(part, dv="magnitude", within="round", subject="participant").iloc[0]
        first = part.loc[part["round"] == 1, "magnitude"].mean()
        final = part.loc[part["round"] == last, "magnitude"].mean()
        rows.append(
            result_row(
                "Friedman",
                f"{condition}: |{column}| round 1 vs round {last}",
                result["Q"],
                result["ddof1"],
                result["p_unc"],
                effect_size=result["W"],
                effect_size_name="Kendall W",
                n=part["participant"].nunique(),
                note=f"mean {first:.6g} -> {final:.6g}",
            )
        )
    if not rows:
        raise AnalysisError(f"no condition has 2 participants with {column} at round 1 and round {last}")
    return result_frame(rows)


def tracking_spearman(rounds: pd.DataFrame, dimension: str = "over_under") -> pd.DataFrame:
    """Spearman of the true style change (round 1 to last) vs the change of signed ``epsilon`` (synthetic people)."""
    true = first_and_last(rounds, TRUE_CHANGE[dimension])
    estimated = first_and_last(rounds, f"epsilon_{dimension}")
    both = pd.DataFrame({"true": true["last"] - true["first"]}).join(
        pd.DataFrame({"estimated": estimated["last"] - estimated["first"]}), how="inner"
    )
    if len(both) < 3:
        raise AnalysisError(f"tracking needs the true {TRUE_CHANGE[dimension]} of at least 3 people; got {len(both)}")
    if both["true"].nunique() < 2 or both["estimated"].nunique() < 2:
        raise AnalysisError(
            f"tracking ({dimension}): the true change of {TRUE_CHANGE[dimension]} or of epsilon is the same for "
            "every person (nobody was coached or drifted along it), so a rank correlation is undefined"
        )
    result = pg.corr(both["true"], both["estimated"], method="spearman").iloc[0]
    ci = np.atleast_1d(np.asarray(result["CI95"], float))
    low, high = (float(ci[0]), float(ci[-1])) if ci.size == 2 else (np.nan, np.nan)
    return result_frame(
        [
            result_row(
                "Spearman",
                f"true change of {TRUE_CHANGE[dimension]} ~ change of eps_{dimension}",
                result["r"],
                len(both) - 2,
                result["p_val"],
                effect_size=result["r"],
                effect_size_name="rho",
                ci_low=low,
                ci_high=high,
                n=len(both),
            )
        ]
    )


def change_per_round(rounds: pd.DataFrame, column: str) -> pd.DataFrame:
    """Fig. 2 / Fig. 3's data: per condition and round, mean and SE of ``|column|_i - |column|_1``: the opposite
    sign of :func:`delta_epsilon` (here negative = moved toward ``w*``, there positive)."""
    data = rounds.dropna(subset=[column]).assign(magnitude=lambda f: f[column].abs())
    first = data[data["round"] == 1].set_index("participant")["magnitude"]
    data = data[data["participant"].isin(first.index)]
    data = data.assign(change=data["magnitude"].to_numpy() - first.loc[data["participant"]].to_numpy())
    out = data.groupby(["condition", "round"])["change"].agg(["mean", "std", "count"]).reset_index()
    out["se"] = out["std"] / np.sqrt(out["count"])
    order = {c: i for i, c in enumerate(CONDITIONS)}
    return out.sort_values(["condition", "round"], key=lambda s: s.map(order) if s.name == "condition" else s)


def standardized_means(values: pd.DataFrame, column: str = "delta_epsilon") -> dict[str, float]:
    """Per condition: the mean of ``values[column]`` over the pooled within-condition SD.

    The pooled SD is ``sqrt(sum_c (n_c - 1) s_c^2 / sum_c (n_c - 1))``, the root of the one-way ANOVA's error mean
    square behind Tukey's HSD, so with equal groups of ``n`` a contrast's statistic is the difference of two of
    these numbers times ``sqrt(n)``. Unlike
    ``epsilon`` itself (a distance in one model's embedding space) they compare across models and with the paper
    (Table II: 0.33 / -0.30 / 0.01 with SD 0.2 each is 1.65 / -1.50 / 0.05). The pooled SD is that of the
    conditions with at least two values; NaN for a condition with fewer (its mean has no spread of its own), and for
    every condition when none has two values or they have no spread (the pooled SD cannot be computed).
    """
    groups = {c: g[column].dropna() for c, g in values.groupby("condition")}
    spread = [g for g in groups.values() if len(g) > 1]
    dof = sum(len(g) - 1 for g in spread)
    pooled = math.sqrt(sum((len(g) - 1) * g.var(ddof=1) for g in spread) / dof) if dof else math.nan
    return {
        c: float(groups[c].mean() / pooled) if len(groups[c]) > 1 and pooled > 0 else math.nan
        for c in CONDITIONS
        if c in groups
    }


def table_two(rounds: pd.DataFrame, dimensions=("over_under",)) -> tuple[tuple, list]:
    """Table II's objective rows: mean (SD) of ``delta_epsilon`` per condition and the one-way ANOVA's p, and
    below each the means in pooled SDs (:func:`standardized_means`)."""
    headers = ("metric", *[c.capitalize() if c != "none" else "None" for c in CONDITIONS], "p-value")
    rows = []
    for d in dimensions:
        values = delta_epsilon(rounds, d)
        rows.append(
            table_two_row(f"delta eps_{d}", values, "delta_epsilon", lambda d=d: delta_epsilon_anova(rounds, d))
        )
        standardized = standardized_means(values)
        rows.append(
            [
                f"delta eps_{d} / pooled SD",
                *[f"{standardized[c]:.2f}" if np.isfinite(standardized.get(c, np.nan)) else "-" for c in CONDITIONS],
                "-",
            ]
        )
    return headers, rows


def table_two_row(metric: str, values: pd.DataFrame, column: str, test) -> list:
    """One row of Table II: ``metric``, mean (SD) of ``values[column]`` per condition (``-`` below 2 values) and
    the p of ``test()`` (a result frame; ``not run: 2 in adversarial, needs 4`` when a condition has too few
    participants for it, ``-`` when it cannot run otherwise)."""
    cells = []
    for condition in CONDITIONS:
        v = values.loc[values["condition"] == condition, column]
        cells.append(f"{v.mean():.2f} ({v.std(ddof=1):.2f})" if len(v) > 1 else "-")
    try:
        p = float(test()["p"].iloc[0])
        p_text = "p < .001" if p < 0.001 else f"p = {p:.3f}"
    except TooFewParticipants as error:  # said in the cell: a '-' would read as a test that failed to compute
        where = getattr(error, "condition", None)
        p_text = f"not run: {error.have} in {where}, needs {error.need}" if where else f"not run: needs {error.need}"
    except AnalysisError:
        p_text = "-"
    return [metric, *cells, p_text]
