"""Survival analysis of reaching the goal (MIND MELD Sec. VI, Fig. 4): Kaplan-Meier curves and log-rank tests.

Time is the iteration (the number of demonstrations the agent has learned from); the event
is the agent's ``k``-th evaluation that reached the goal, for ``k = 1..4``. A participant's
agent that never reached the goal ``k`` times is censored at its last evaluated iteration.
Built on scipy (``stats.ecdf`` of right-censored data: the Kaplan-Meier estimate with its
log-log pointwise CI) and statsmodels (``duration.survfunc.survdiff``: the k-sample log-rank
test); why not lifelines: ``docs/analysis.md``.
"""

from __future__ import annotations

import warnings
from itertools import combinations

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.duration.survfunc import survdiff

from mindmeld_lfd.analysis.results import LFD_CONDITIONS, holm, require_conditions, result_frame, result_row
from mindmeld_lfd.errors import AnalysisError

GOAL_COUNTS = (1, 2, 3, 4)
"""The ``k`` of Fig. 4a-d: reaching the goal once, twice, three and four times."""


def goal_events(trials: pd.DataFrame, k: int) -> pd.DataFrame:
    """One row per (participant, condition): ``duration`` (iteration of the ``k``-th goal, else the last
    iteration evaluated) and ``event`` (1 if the goal was reached ``k`` times, 0 if censored)."""
    if k < 1:
        raise AnalysisError(f"k must be >= 1 (the number of times the goal is reached), got {k}")
    rows = []
    for (participant, condition), group in trials.groupby(["participant", "condition"], sort=True):
        group = group.sort_values("iteration")
        reached = np.cumsum(group["goal_reached"].to_numpy(dtype=int))
        hit = np.flatnonzero(reached >= k)
        iterations = group["iteration"].to_numpy()
        if hit.size:
            rows.append((participant, condition, float(iterations[hit[0]]), 1))
        else:
            rows.append((participant, condition, float(iterations.max()), 0))
    return pd.DataFrame(rows, columns=["participant", "condition", "duration", "event"])


def kaplan_meier(durations, events) -> pd.DataFrame:
    """Kaplan-Meier survival ``S(t)`` with its 95 % log-log CI, one row per observed time (and ``t = 0``):
    ``time, survival, ci_low, ci_high``. Where the CI is undefined (``S`` = 1 or 0) it is ``S`` itself."""
    durations = np.asarray(durations, float)
    events = np.asarray(events, int)
    if durations.size == 0:
        raise AnalysisError("a Kaplan-Meier curve needs at least one observation")
    data = stats.CensoredData.right_censored(durations, 1 - events)
    sf = stats.ecdf(data).sf
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # "undefined at some observations": where S is 1 or 0
        ci = sf.confidence_interval(0.95, method="log-log")
    time, survival = sf.quantiles, sf.probabilities
    low = np.where(np.isfinite(ci.low.probabilities), ci.low.probabilities, survival)
    high = np.where(np.isfinite(ci.high.probabilities), ci.high.probabilities, survival)
    if time[0] > 0:
        time, survival, low, high = (np.r_[0.0, time], np.r_[1.0, survival], np.r_[1.0, low], np.r_[1.0, high])
    return pd.DataFrame({"time": time, "survival": survival, "ci_low": low, "ci_high": high})


def goal_curves(trials: pd.DataFrame, goal_counts=GOAL_COUNTS, wanted=LFD_CONDITIONS) -> pd.DataFrame:
    """Fig. 4's curves: ``k, condition, iteration, probability`` (``1 - S``: the probability of having
    reached the goal ``k`` times by that iteration) with its CI, per condition present, and ``observed_to``:
    the condition's last evaluated iteration, past which the curve says nothing (:func:`probability_at`).
    ``wanted``: the conditions to draw (default the paper's three; ``(UPPER_BOUND,)`` for oracle-DAgger's)."""
    conditions = require_conditions(trials, "Kaplan-Meier of reaching the goal", at_least=1, wanted=wanted)
    last_iteration = trials.groupby("condition")["iteration"].max()
    frames = []
    for k in goal_counts:
        events = goal_events(trials, k)
        for condition in conditions:
            rows = events[events["condition"] == condition]
            curve = kaplan_meier(rows["duration"], rows["event"])
            frames.append(
                pd.DataFrame(
                    {
                        "k": k,
                        "condition": condition,
                        "iteration": curve["time"],
                        "probability": 1.0 - curve["survival"],
                        "ci_low": 1.0 - curve["ci_high"],
                        "ci_high": 1.0 - curve["ci_low"],
                        "n": len(rows),
                        "observed_to": float(last_iteration[condition]),
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)


def _logrank_row(test: str, groups: str, durations, events, labels, note: str) -> dict:
    """One log-rank row; without any event (or with a singular variance) the test is undefined: a note, no
    statistic, df or p."""
    k = len(set(labels)) - 1
    if events.sum() == 0:
        return result_row(test, groups, n=len(durations), note=f"{note}; could not run: no events")
    try:
        statistic, p = survdiff(durations, events, labels)
    except np.linalg.LinAlgError:
        return result_row(test, groups, n=len(durations), note=f"{note}; could not run: singular variance")
    return result_row(test, groups, statistic, k, p, n=len(durations), note=note)


def logrank_tests(durations, events, groups, *, what: str = "") -> pd.DataFrame:
    """Log-rank tests of equal survival: overall across all groups (chi2 with ``g - 1`` df) and each pair
    (Holm-adjusted over the pairs). ``durations``, ``events``, ``groups`` are parallel arrays."""
    durations = np.asarray(durations, float)
    events = np.asarray(events, int)
    groups = np.asarray(groups, dtype=object)
    labels = list(dict.fromkeys(groups))
    if len(labels) < 2:
        raise AnalysisError(f"a log-rank test{what} needs at least two groups, got {labels}")
    prefix = f"log-rank{what}"
    rows = [
        _logrank_row(
            prefix, " vs ".join(labels), durations, events, groups, f"events {int(events.sum())} of {len(events)}"
        )
    ]
    pairs = []
    for a, b in combinations(labels, 2):
        ia, ib = groups == a, groups == b
        pair = ia | ib
        note = f"events {int(events[ia].sum())} vs {int(events[ib].sum())}"
        pairs.append(
            _logrank_row(f"{prefix} (pairwise)", f"{a} vs {b}", durations[pair], events[pair], groups[pair], note)
        )
    return result_frame(rows + holm(pairs))


def goal_logrank(trials: pd.DataFrame, goal_counts=GOAL_COUNTS) -> pd.DataFrame:
    """Fig. 4's tests for each ``k``: overall and pairwise log-rank tests between the conditions present."""
    conditions = require_conditions(trials, "the log-rank test of reaching the goal")
    frames = []
    for k in goal_counts:
        events = goal_events(trials[trials["condition"].isin(conditions)], k)
        order = {c: i for i, c in enumerate(conditions)}
        events = events.sort_values("condition", key=lambda s: s.map(order), kind="stable")
        frames.append(
            logrank_tests(events["duration"], events["event"], events["condition"], what=f", goal reached {k}x")
        )
    return pd.concat(frames, ignore_index=True)


def observed_to(curves: pd.DataFrame, condition: str) -> float:
    """The last iteration at which ``condition`` was evaluated (``curves``' ``observed_to``; without that column
    the curve's last time); NaN if the condition has no curve."""
    rows = curves[curves["condition"] == condition]
    if rows.empty:
        return float("nan")
    return float(rows["observed_to"].max() if "observed_to" in rows else rows["iteration"].max())


def probability_at(curves: pd.DataFrame, k: int, condition: str, iteration: float) -> float:
    """The probability of having reached the goal ``k`` times by ``iteration`` (a step function). NaN if the
    condition has no curve, and NaN past its last evaluated iteration (:func:`observed_to`): no agent was
    evaluated there, so the curve is not carried forward."""
    rows = curves[(curves["k"] == k) & (curves["condition"] == condition)]
    if rows.empty or iteration > observed_to(curves, condition):
        return float("nan")
    rows = rows[rows["iteration"] <= iteration]
    return float(rows["probability"].iloc[-1]) if len(rows) else float("nan")
