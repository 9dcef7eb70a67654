"""Table II's subjective rows of the Reciprocal MIND MELD study (Reciprocal Sec. V-b), from people's answers.

Five metrics per participant, scored by :func:`~mindmeld_lfd.analysis.questionnaires.scale_scores`:

* ``workload`` (raw NASA-TLX), ``likeability`` and ``intelligence`` (Godspeed): the questionnaires given
  once at the end, stored as ``nasa_tlx:CONDITION`` / ``godspeed:CONDITION`` with the participant's
  store condition (``cooperative``, ``adversarial``, ``no_feedback``);
* ``delta trust`` and ``delta fluency``: Jian et al.'s trust and Hoffman's human-robot fluency asked after
  every round (``jian_trust:roundK``, ``fluency:roundK``), the score after the study's last round minus
  the score after round 1 (the paper: "the change in Trust and Fluency between rounds one and four").

Across the three conditions (between subjects): one-way ANOVA and Tukey's HSD
(:func:`~mindmeld_lfd.analysis.reciprocal.one_way_anova_tukey`), and the table's mean (SD) per condition.
A participant with an incomplete response set, or without both rounds, has no value for that metric.
"""

from __future__ import annotations

from collections.abc import Mapping

import pandas as pd

from mindmeld_lfd.analysis.questionnaires import scale_scores
from mindmeld_lfd.analysis.reciprocal import (
    CONDITIONS,
    FROM_STORE,
    feedback_conditions,
    one_way_anova_tukey,
    table_two_row,
)
from mindmeld_lfd.errors import AnalysisError

AT_THE_END = (("workload", "nasa_tlx", "workload"), ("likeability", "godspeed", "likeability"),
              ("intelligence", "godspeed", "intelligence"))  # fmt: skip
"""(metric, instrument, scale) of the questionnaires given once at the end."""
CHANGES = (("delta trust", "jian_trust", "trust"), ("delta fluency", "fluency", "fluency"))
"""(metric, instrument, scale) of the questionnaires given after each round: last round minus round 1."""
METRICS = tuple(m for m, _, _ in AT_THE_END + CHANGES)
"""Table II's subjective rows, in the paper's order."""
VALUE_COLUMNS = ("participant", "condition", "metric", "value")


def _round(condition) -> int | None:
    text = str(condition or "")
    return int(text[5:]) if text.startswith("round") and text[5:].isdigit() else None


def subjective_values(
    surveys: pd.DataFrame, participants: pd.DataFrame, rounds: int, item_set: Mapping | None = None
) -> tuple[pd.DataFrame, list[str]]:
    """One row per participant and metric (:data:`VALUE_COLUMNS`; ``condition`` the paper's name) and what was
    left out and why. ``rounds``: the study's last round (round 1 is the first)."""
    if rounds < 2:
        raise AnalysisError(f"the change between rounds needs a study of at least 2 rounds, got {rounds}")
    condition = feedback_conditions(participants)
    scores = scale_scores(surveys, item_set)
    rows, problems = [], []
    for metric, base, scale in AT_THE_END:
        part = scores[(scores["instrument"] == base) & (scores["scale"] == scale)]
        for r in part.itertuples(index=False):
            mine = condition.get(r.participant)
            if mine is None or FROM_STORE.get(r.condition) != mine:
                problems.append(
                    f"{metric}: {base}:{r.condition} of participant {r.participant} is not the questionnaire of its "
                    f"feedback condition ({mine or 'none stored'}); left out"
                )
            elif pd.isna(r.score):
                problems.append(f"{metric}: participant {r.participant}'s {base} answers are incomplete; left out")
            else:
                rows.append((r.participant, mine, metric, float(r.score)))
    for metric, base, scale in CHANGES:
        part = scores[(scores["instrument"] == base) & (scores["scale"] == scale)]
        part = part.assign(round=[_round(c) for c in part["condition"]])
        for participant, answers in part.groupby("participant", sort=True):
            by_round = dict(zip(answers["round"], answers["score"]))
            first, last = by_round.get(1), by_round.get(rounds)
            if participant not in condition:
                problems.append(f"{metric}: participant {participant} has no feedback condition; left out")
            elif first is None or last is None or pd.isna(first) or pd.isna(last):
                missing = [f"round{k}" for k, v in ((1, first), (rounds, last)) if v is None or pd.isna(v)]
                problems.append(
                    f"{metric}: participant {participant} has no complete {base} answers after "
                    f"{' and '.join(missing)}; left out"
                )
            else:
                rows.append((participant, condition[participant], metric, float(last) - float(first)))
    return pd.DataFrame(rows, columns=list(VALUE_COLUMNS)), problems


def subjective_test(values: pd.DataFrame, metric: str, conditions=None) -> pd.DataFrame:
    """One-way ANOVA of ``metric`` across the feedback conditions, then Tukey's HSD for every pair; ``conditions``
    (default: those with a value): the study's, so that a condition nobody has answered in yet refuses the test
    rather than dropping out of it."""
    data = values[values["metric"] == metric].rename(columns={"value": metric})
    if data.empty:
        raise AnalysisError(f"no participant has a {metric} value")
    return one_way_anova_tukey(data, metric, metric, conditions)


def subjective_table(values: pd.DataFrame, conditions=None) -> tuple[tuple, list]:
    """Table II's subjective rows: mean (SD) per condition and the one-way ANOVA's p (``-`` where it cannot run;
    ``conditions`` as in :func:`subjective_test`)."""
    headers = ("metric", *[c.capitalize() if c != "none" else "None" for c in CONDITIONS], "p-value")
    rows = [
        table_two_row(m, values[values["metric"] == m], "value", lambda m=m: subjective_test(values, m, conditions))
        for m in METRICS
    ]
    return headers, rows


def subjective_summary(values: pd.DataFrame, tests: Mapping[str, pd.DataFrame]) -> dict:
    """The JSON of the subjective rows: per metric, n / mean / SD per condition, the ANOVA's F, df and p, and each
    Tukey pair's p (``tests``: metric -> :func:`subjective_test`'s frame, for the metrics that ran)."""
    out = {}
    for metric in METRICS:
        part = values[values["metric"] == metric]
        by = part.groupby("condition")["value"]
        entry = {
            "n": {c: int(n) for c, n in by.size().items()},
            "mean": {c: float(m) for c, m in by.mean().items()},
            "sd": {c: float(s) for c, s in by.std(ddof=1).items() if pd.notna(s)},
        }
        frame = tests.get(metric)
        if frame is not None and len(frame):
            anova = frame.iloc[0]
            entry.update(
                F=float(anova["statistic"]), df=[int(anova["df"]), int(anova["df2"])], anova_p=float(anova["p"])
            )
            entry["tukey_p"] = {
                str(r.groups).split(": ", 1)[1]: float(r.p) for r in frame.iloc[1:].itertuples(index=False)
            }
        out[metric] = entry
    return out
