"""Correlations of MIND MELD's H2 and H4 (Sec. VI, Fig. 6) and of the synthetic teachers' true styles.

* H2: each embedding dimension ``w_j`` against each DTW measure (over/under, delay), pooled
  over all participants (paper: r(116) = -.47 and .49, p < .001).
* H4: each DTW measure against MIND MELD's advantage over DAgger, the participant's mean
  final distance under DAgger minus that under MIND MELD (positive: MIND MELD ends closer
  to the goal; paper: delay, r(40) = .36, p = .017).
* Synthetic extra: each measure and each embedding dimension against the teacher's true
  style (``log gain`` and ``delay`` of the stored ``true_style``), which no person has.

Pearson's r with ``df = n - 2`` and its Fisher-z 95 % CI (scipy); Spearman's rho besides, its p exact (every
permutation) up to :data:`EXACT_SPEARMAN_MAX_N` pairs, where scipy's t approximation is far off (rho = 1 of 5
people: 1.4e-24 against the exact 2/120), scipy's t approximation above.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pandas as pd
from scipy import stats

from mindmeld_lfd.analysis.distance import distance_by_condition
from mindmeld_lfd.analysis.results import result_frame, result_row
from mindmeld_lfd.errors import AnalysisError

STYLE_MEASURES = ("over_under", "delay")
"""The DTW measures of :mod:`mindmeld_lfd.style.measures`: log gain of over/under-correction, delay (s)."""
TRUE_STYLE = {"over_under": "log_gain", "delay": "delay"}
"""Which true-style parameter each measure estimates."""
EXACT_SPEARMAN_MAX_N = 8
"""Up to this many pairs Spearman's p counts every permutation (8! = 40,320 of them, 0.05 s)."""


def spearman_exact_p(x, y) -> float:
    """Two-sided p of Spearman's rho under the permutation null: the share of the ``n!`` orderings of ``y``
    against ``x`` whose |rho| reaches the observed one (ties kept as average ranks)."""
    rank_x = stats.rankdata(x) - (len(x) + 1) / 2
    rank_y = stats.rankdata(y) - (len(y) + 1) / 2
    orders = np.array(list(itertools.permutations(range(len(y)))))
    scale = np.sqrt((rank_x**2).sum() * (rank_y**2).sum())
    rho = rank_y[orders] @ rank_x / scale
    observed = abs(rank_x @ rank_y / scale)
    return float(np.mean(np.abs(rho) >= observed - 1e-12))


def correlation(x, y, *, method: str = "pearson", test: str = "", groups: str = "") -> dict:
    """One result row: Pearson's r (CI by Fisher z) or Spearman's rho of ``x`` and ``y``, ``df = n - 2``."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = len(x)
    name = (f"{test} (Spearman)" if method == "spearman" else test) if test else f"{method} correlation"
    if n < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        raise AnalysisError(
            f"{name} ({groups or 'x and y'}) needs at least 3 pairs that vary; got {n} pair(s)"
            + (" with a constant variable" if n >= 3 else "")
        )
    if method == "pearson":
        result = stats.pearsonr(x, y)
        ci = result.confidence_interval(0.95)
        return result_row(
            name, groups, result.statistic, n - 2, result.pvalue, effect_size=result.statistic,
            effect_size_name="r", ci_low=ci.low, ci_high=ci.high, n=n,
        )  # fmt: skip
    if method == "spearman":
        result = stats.spearmanr(x, y)
        p = spearman_exact_p(x, y) if n <= EXACT_SPEARMAN_MAX_N else result.pvalue
        return result_row(
            name, groups, result.statistic, n - 2, p, effect_size=result.statistic, effect_size_name="rho", n=n,
        )  # fmt: skip
    raise AnalysisError(f"method must be 'pearson' or 'spearman', got {method!r}")


def embedding_matrix(embeddings: pd.DataFrame, source: str | None = None) -> pd.DataFrame:
    """Participants x ``w_0..w_{d-1}``: each participant's embedding from ``source`` (default: the first stored
    per participant, ``calibration`` when there is one)."""
    if embeddings.empty:
        raise AnalysisError("no embeddings w^(p) in the store (MIND MELD writes one per participant)")
    rows = {}
    for participant, group in embeddings.groupby("participant", sort=True):
        chosen = group[group["source"] == (source or "calibration")]
        if chosen.empty and source is None:
            chosen = group
        if not chosen.empty:
            rows[participant] = list(chosen["vector"].iloc[0])
    dims = {len(v) for v in rows.values()}
    if len(dims) > 1:
        raise AnalysisError(f"embeddings of different dimensions in one study: {sorted(dims)}")
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.columns = [f"w_{j}" for j in range(frame.shape[1])]
    frame.index.name = "participant"
    return frame


def _pairs(
    left: pd.DataFrame, right: pd.DataFrame, test: str, both: bool = False, spearman: bool = False
) -> pd.DataFrame:
    joined = left.join(right, how="inner")
    methods = ("pearson", "spearman") if both else ("spearman",) if spearman else ("pearson",)
    rows = []
    for a in left.columns:
        for b in right.columns:
            for method in methods:
                try:
                    rows.append(correlation(joined[a], joined[b], method=method, test=test, groups=f"{a} ~ {b}"))
                except AnalysisError as exc:
                    rows.append(result_row(test, f"{a} ~ {b}", n=len(joined), note=f"could not run: {exc}"))
    return result_frame(rows)


def embedding_style_correlations(embeddings: pd.DataFrame, style: pd.DataFrame) -> pd.DataFrame:
    """H2: Pearson r of each embedding dimension with each DTW measure, pooled over all participants."""
    w = embedding_matrix(embeddings)
    measures = style.set_index("participant")[list(STYLE_MEASURES)]
    if w.join(measures, how="inner").shape[0] < 3:
        raise AnalysisError(
            f"H2 needs embeddings and DTW measures of at least 3 participants; {len(w.join(measures, how='inner'))} have both"
        )
    return _pairs(w, measures, "H2 embedding ~ DTW measure")


def mindmeld_advantage(trials: pd.DataFrame) -> pd.Series:
    """Per participant: mean final distance under DAgger minus under MIND MELD (m; positive = MIND MELD better)."""
    per = distance_by_condition(trials).pivot(index="participant", columns="condition", values="final_distance")
    missing = [c for c in ("dagger", "mindmeld") if c not in per.columns]
    if missing:
        raise AnalysisError(
            f"MIND MELD's advantage over DAgger needs evaluations of {' and '.join(missing)}; none stored"
        )
    return (per["dagger"] - per["mindmeld"]).dropna().rename("advantage")


def advantage_correlations(trials: pd.DataFrame, style: pd.DataFrame) -> pd.DataFrame:
    """H4: Pearson r of each DTW measure with MIND MELD's advantage over DAgger (test participants)."""
    advantage = mindmeld_advantage(trials).to_frame()
    return _pairs(style.set_index("participant")[list(STYLE_MEASURES)], advantage, "H4 DTW measure ~ advantage")


def true_styles(participants: pd.DataFrame) -> pd.DataFrame:
    """Participants x true style (``log_gain``, ``delay``) of the synthetic teachers; empty for people."""
    rows = {}
    for participant, text in zip(participants["participant"], participants["true_style"]):
        if text is None or (isinstance(text, float) and math.isnan(text)):
            continue
        style = json.loads(text) if isinstance(text, str) else dict(text)
        if "gain" in style and "delay" in style and float(style["gain"]) > 0:
            rows[participant] = {"log_gain": math.log(float(style["gain"])), "delay": float(style["delay"])}
    frame = pd.DataFrame.from_dict(rows, orient="index", columns=["log_gain", "delay"])
    frame.index.name = "participant"
    return frame


def true_style_correlations(
    participants: pd.DataFrame, style: pd.DataFrame, embeddings: pd.DataFrame, why_none: str = "a study of people"
) -> pd.DataFrame:
    """Synthetic extra: each DTW measure against the true parameter it estimates, and each embedding dimension
    against each true parameter (Pearson and Spearman). ``why_none``: why no participant has a true style, the
    refusal's reason then (:func:`~mindmeld_lfd.analysis.participant_kinds.why_no_true_style`)."""
    truth = true_styles(participants)
    if truth.empty:
        raise AnalysisError(f"no true styles stored ({why_none}): the synthetic-teacher check does not apply")
    rows = []
    measures = style.set_index("participant")
    joined = measures.join(truth.add_prefix("true_"), how="inner")
    for measure, parameter in TRUE_STYLE.items():
        for method in ("pearson", "spearman"):
            groups = f"{measure} ~ true {parameter}"
            try:
                rows.append(
                    correlation(
                        joined[measure],
                        joined[f"true_{parameter}"],
                        method=method,
                        test="DTW measure ~ true style",
                        groups=groups,
                    )
                )
            except AnalysisError as exc:
                rows.append(result_row("DTW measure ~ true style", groups, n=len(joined), note=f"could not run: {exc}"))
    frame = result_frame(rows)
    if not embeddings.empty:
        frame = pd.concat(
            [frame, _pairs(embedding_matrix(embeddings), truth, "embedding ~ true style", both=True)], ignore_index=True
        )
    return frame


def experience_correlations(scores: pd.DataFrame, embeddings: pd.DataFrame, trials: pd.DataFrame) -> pd.DataFrame:
    """H2's survey part and the covariate check: Spearman's rho of each prior-experience scale (video games,
    driving) with each embedding dimension (paper: rho = .19, p = .038 for video games) and with MIND MELD's
    advantage over DAgger (paper: no confounding covariate)."""
    experience = scores[(scores["instrument"] == "prior_experience") & scores["score"].notna()]
    if experience.empty:
        raise AnalysisError("no complete prior-experience answers (instrument prior_experience)")
    table = experience.pivot_table(index="participant", columns="scale", values="score", aggfunc="mean")
    table.index.name = "participant"
    frames = []
    if not embeddings.empty:
        frames.append(_pairs(table, embedding_matrix(embeddings), "prior experience ~ embedding", spearman=True))
    try:
        advantage = mindmeld_advantage(trials).to_frame()
    except AnalysisError:
        advantage = None
    if advantage is not None:
        frames.append(_pairs(table, advantage, "prior experience ~ advantage (covariate)", spearman=True))
    if not frames:
        raise AnalysisError("prior experience has nothing to be compared with: no embeddings and no advantage")
    return pd.concat(frames, ignore_index=True)
