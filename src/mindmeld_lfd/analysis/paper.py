"""The MIND MELD paper's published numbers (Sec. VI, Table I) and how this run's results line up with them."""

from __future__ import annotations

import math

import pandas as pd

from mindmeld_lfd.analysis.render import number
from mindmeld_lfd.analysis.repeated import NoVariation, TooFewParticipants
from mindmeld_lfd.analysis.results import not_run_reason
from mindmeld_lfd.analysis.survival import observed_to, probability_at

Z95 = 1.959963984540054
PAIRS = (("mindmeld", "dagger", "MELD-DAgger"), ("mindmeld", "bc", "MELD-BC"), ("dagger", "bc", "DAgger-BC"))
TABLE_ONE_PAPER = {
    "workload": ("-8.1 (2.8) p = .005", "-10.0 (2.8) p < .001", "-2.0 (2.9) p = .87"),
    "likeability": ("1.1 (.25) p = .004", "1.4 (.28) p = .001", ".31 (.27) p = .37"),
    "intelligence": ("1.2 (.32) p = .008", "1.7 (.31) p < .001", ".53 (.31) p = .35"),
    "trust": ("0.80 (.16) p < .001", "1.1 (.14) p < .001", "0.32 (.14) p = .192"),
    "distance": ("-4.5 (.88) p < .001", "-7.7 (.80) p < .001", "-3.2 (.82) p = .01"),
}
"""Table I: mean (SD, as printed) of the difference between the agents and its p value."""


def _pair_cell(frame: pd.DataFrame | None, a: str, b: str) -> str:
    if frame is None:
        return "could not run"
    rows = frame[(frame["test"] == "paired t (post hoc)") & (frame["groups"] == f"{a} vs {b}")]
    if rows.empty:
        return "-"
    r = rows.iloc[0]
    if (reason := not_run_reason(r["note"])) is not None:  # a pair with identical values: no test
        return reason.split(" (", 1)[0]
    mean = (r["ci_low"] + r["ci_high"]) / 2
    se = (r["ci_high"] - r["ci_low"]) / (2 * Z95)
    return f"{number(mean, 3)} ({number(se, 2)}) p = {number(r['p_adjusted'], 3)}"


def not_run_cell(reason: Exception) -> str:
    """A Table I cell for a comparison that could not run: how many participants it had and needs when that
    was the reason, else a pointer to the report's "What could not run" list (which has the whole reason)."""
    if isinstance(reason, TooFewParticipants):
        return f"too few participants ({reason.have}; the test needs {reason.need})"
    if isinstance(reason, NoVariation):
        return "no variation between conditions: identical values"
    return "could not run (see What could not run)"


def table_one(distance, subjective: dict) -> tuple[tuple, list]:
    """Table I's layout: one row per metric, one column per pair of agents, this run and the paper.

    ``distance`` and each value of ``subjective`` (keyed by metric) is the comparison's result frame, the
    :class:`~mindmeld_lfd.errors.AnalysisError` that stopped it (the cell says why), or None: no data."""
    headers = ("metric", *[f"{name} (this run)" for _, _, name in PAIRS], *[f"{name} (paper)" for _, _, name in PAIRS])
    rows = []
    for metric in ("workload", "likeability", "intelligence", "trust", "distance"):
        frame = distance if metric == "distance" else subjective.get(metric)
        if frame is None:
            ours = ["no data"] * len(PAIRS)
        elif isinstance(frame, Exception):
            ours = [not_run_cell(frame)] * len(PAIRS)
        else:
            ours = [_pair_cell(frame, a, b) for a, b, _ in PAIRS]
        rows.append([metric, *ours, *TABLE_ONE_PAPER[metric]])
    return headers, rows


def _row(frame: pd.DataFrame | None, test: str, groups: str, column: str = "p") -> float:
    if frame is None:
        return math.nan
    rows = frame[(frame["test"] == test) & (frame["groups"] == groups)]
    return float(rows[column].iloc[0]) if len(rows) else math.nan


def _strongest(frame: pd.DataFrame | None, measure: str, right: bool = True) -> str:
    """The embedding dimension (or row) with the largest |r| involving ``measure``, as ``r(df) = x, p = y``."""
    if frame is None:
        return "could not run"
    involved = frame[frame["groups"].str.contains(measure, regex=False)]
    rows = involved[involved["statistic"].notna()]
    if rows.empty:
        return "could not run" if len(involved) else "-"
    r = rows.loc[rows["statistic"].abs().idxmax()]
    symbol = r["effect_size_name"] or "r"
    return f"{r['groups']}: {symbol}({number(r['df'])}) = {number(r['statistic'], 3)}, p = {number(r['p'], 3)}"


def paper_rows(frames: dict) -> list[list[str]]:
    """``[result, paper, this run]`` rows for the "paper vs this run" table."""
    rows = []
    logrank = frames.get("logrank")
    for k, word in ((1, "once"), (2, "twice"), (3, "three times"), (4, "four times")):
        groups = _row_groups(logrank, f"log-rank, goal reached {k}x")
        p = _row(logrank, f"log-rank, goal reached {k}x", groups) if groups else math.nan
        rows.append(
            [
                f"log-rank, reaching the goal {word}",
                "p < .001",
                f"p = {number(p, 3)}" if not math.isnan(p) else "could not run",
            ]
        )
    for entry in goal_probabilities(frames.get("curves")):
        rows.append([entry["result"], entry["paper"], entry["this_run"]])
    poisson = frames.get("poisson")
    for b, paper in (("dagger", "2.1x (p < .001)"), ("bc", "2.6x (p < .001)")):
        rr = _row(poisson, "Poisson GEE rate ratio", f"mindmeld vs {b}", "effect_size")
        p = _row(poisson, "Poisson GEE rate ratio", f"mindmeld vs {b}", "p_adjusted")
        rows.append(
            [
                f"goal count rate ratio MIND MELD / {b}",
                paper,
                f"{number(rr, 3)}x (p = {number(p, 3)})" if not math.isnan(rr) else "could not run",
            ]
        )
    summary = frames.get("distance_summary")
    for condition, paper in (
        ("mindmeld", "M = 20.4, SD = 5.58"),
        ("dagger", "M = 24.8, SD = 5.92"),
        ("bc", "M = 28.2, SD = 4.86"),
    ):
        ours = "could not run"
        if summary is not None and condition in set(summary["condition"]):
            r = summary[summary["condition"] == condition].iloc[0]
            ours = f"M = {number(r['mean'], 3)}, SD = {number(r['sd'], 3) or '-'}"  # one participant: no SD
        rows.append([f"mean final distance, {condition}", paper, ours])
    h1 = frames.get("h1")
    for group, paper in (("calibration", "55 %"), ("test", "37.6 %")):
        rows.append(
            [
                f"H1 label improvement, {group} participants",
                paper,
                _percent(_row(h1, "H1 label improvement", group, "effect_size")),
            ]
        )
    rows.append(["H2 embedding ~ over/under", "r(116) = -.47, p < .001", _strongest(frames.get("h2"), "over_under")])
    rows.append(["H2 embedding ~ delay", "r(116) = .49, p < .001", _strongest(frames.get("h2"), "delay")])
    rows.append(
        ["H4 delay ~ MIND MELD's advantage over DAgger", "r(40) = .36, p = .017", _strongest(frames.get("h4"), "delay")]
    )
    alpha = frames.get("alpha")
    for scale, paper in (("prior_experience/video_games", ".93"), ("prior_experience/driving", ".93"), ("jian_trust/trust", ".96"),
                         ("godspeed/likeability", ".95"), ("godspeed/intelligence", ".95")):  # fmt: skip
        value = _row(alpha, "Cronbach alpha", scale, "statistic")
        rows.append(
            [f"Cronbach alpha, {scale}", paper, number(value, 3) if not math.isnan(value) else "no survey data"]
        )
    return rows


GOAL_PROBABILITY_ROWS = (
    ("P(goal once) of MIND MELD after iteration 7", "100 %", 1, "mindmeld", 7),
    ("P(goal 3x) of MIND MELD after iteration 9", "> 80 %", 3, "mindmeld", 9),
    ("P(goal 3x) of DAgger after iteration 9", "< 50 %", 3, "dagger", 9),
    ("P(goal 3x) of BC after iteration 9", "< 50 %", 3, "bc", 9),
)
"""The paper's Fig. 4 readings: (row, paper, k, condition, iteration)."""


def goal_probabilities(curves: pd.DataFrame | None) -> list[dict]:
    """The Fig. 4 readings of :data:`GOAL_PROBABILITY_ROWS` on this run's curves, for the table and the JSON:
    ``result, paper, this_run`` (the cell's text), ``k, condition, iteration``, ``probability`` (None when it
    could not be read) and ``observed_to`` (the condition's last evaluated iteration, None without a curve).
    Past ``observed_to`` the probability is not observed, and the cell says how far the study ran."""
    if curves is None:
        return []
    last = max((observed_to(curves, c) for c in curves["condition"].unique()), default=math.nan)
    out = []
    for result, paper, k, condition, iteration in GOAL_PROBABILITY_ROWS:
        value = probability_at(curves, k, condition, iteration)
        until = observed_to(curves, condition)
        if math.isnan(until):
            text = f"could not run ({condition} has no evaluations)"
        elif iteration > until:
            ran = (
                f"the study ran {_iterations(last)}" if until == last else f"{condition} ran to iteration {int(until)}"
            )
            text = f"- (not observed: {ran})"
        else:
            text = _percent(value)
        out.append(
            {
                "result": result,
                "paper": paper,
                "this_run": text,
                "k": k,
                "condition": condition,
                "iteration": iteration,
                "probability": None if math.isnan(value) else value,
                "observed_to": None if math.isnan(until) else int(until),
            }
        )
    return out


def _iterations(n: float) -> str:
    return f"{int(n)} iteration" + ("" if int(n) == 1 else "s")


def _row_groups(frame: pd.DataFrame | None, test: str) -> str:
    if frame is None:
        return ""
    rows = frame[frame["test"] == test]
    return str(rows["groups"].iloc[0]) if len(rows) else ""


def _percent(value: float) -> str:
    return "could not run" if math.isnan(value) else f"{100 * value:.1f} %"
