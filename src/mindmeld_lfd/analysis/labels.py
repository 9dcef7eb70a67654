"""What the calibration ticks say: the DTW style measures and H1's label improvement (MIND MELD Sec. VI).

The store keeps each calibration trial's ticks with the teacher's label ``a_t``, the
optimal label ``o_t`` and, once MIND MELD has corrected them, ``a_t + d_hat_t``. From these:

* the DTW measures (over/under, delay) per participant, by
  :func:`mindmeld_lfd.style.participants.measure_dataset` on the ticks in the exchange format;
* H1: how much MIND MELD improves the labels, per participant
  ``improvement = 1 - MAE(a + d_hat, o) / MAE(a, o)`` over their calibration ticks (the
  definition of :mod:`mindmeld_lfd.meld.evaluate`), its mean per group (paper: 55 % for
  calibration and 37.6 % for test participants) and a paired t test of the two MAEs (pingouin).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pingouin as pg

from mindmeld_lfd.analysis.results import result_frame, result_row
from mindmeld_lfd.errors import AnalysisError


def _labelled(ticks: pd.DataFrame) -> pd.DataFrame:
    ticks = ticks[(ticks["kind"] == "calibration")] if "kind" in ticks else ticks
    return ticks[np.isfinite(ticks["label"]) & np.isfinite(ticks["optimal"])]


def style_measures(ticks: pd.DataFrame) -> pd.DataFrame:
    """One row per participant with calibration ticks: ``participant, over_under, delay, tasks`` (DTW)."""
    from mindmeld_lfd.style.participants import measure_dataset
    from mindmeld_lfd.tasks.dataset import from_frame

    ticks = _labelled(ticks)
    if ticks.empty:
        raise AnalysisError(
            "no calibration ticks with both the teacher's label and the optimal label: the DTW measures need them"
        )
    task = ticks["task"].astype(str)
    if ticks.groupby(["participant", "task"])["iteration"].nunique().max() > 1:
        task = task + "#" + ticks["iteration"].astype(str)
    frame = pd.DataFrame(
        {
            "participant": ticks["participant"].to_numpy(),
            "task": task.to_numpy(),
            "step": ticks["tick"].to_numpy(),
            "time": ticks["time"].to_numpy(),
            "label_0": ticks["label"].to_numpy(),
            "truth_0": ticks["optimal"].to_numpy(),
        }
    )
    return measure_dataset(from_frame(frame, source="the store's calibration ticks"))


def label_errors(ticks: pd.DataFrame) -> pd.DataFrame:
    """Per participant: ``mae_label`` (``a`` vs ``o``), ``mae_corrected`` (``a + d_hat`` vs ``o``), ``improvement``
    (``1 - MAE ratio``, the project's one definition, :func:`mindmeld_lfd.meld.evaluate.label_improvement`) and
    ``improvement_mse``."""
    from mindmeld_lfd.meld.evaluate import label_improvement as improvement_of

    ticks = _labelled(ticks)
    ticks = ticks[np.isfinite(ticks["corrected"])]
    if ticks.empty:
        raise AnalysisError("no corrected labels (a_t + d_hat_t) in the calibration ticks: MIND MELD's H1 needs them")
    rows = []
    for participant, part in ticks.groupby("participant", sort=True):
        result = improvement_of(part["label"].to_numpy(), part["corrected"].to_numpy(), part["optimal"].to_numpy())
        rows.append((participant, result.mae_before, result.mae_after, result.improvement_mae, result.improvement_mse))
    return pd.DataFrame(rows, columns=["participant", "mae_label", "mae_corrected", "improvement", "improvement_mse"])


def label_improvement(ticks: pd.DataFrame, participants: pd.DataFrame) -> pd.DataFrame:
    """H1 per group (calibration, test): mean improvement (effect size) and a paired t test of the two errors."""
    errors = label_errors(ticks).merge(participants[["participant", "group"]], on="participant", how="left")
    rows = []
    for group, part in errors.groupby("group", sort=True):
        if len(part) < 2:
            rows.append(
                result_row(
                    "H1 label improvement", str(group), n=len(part),
                    effect_size=part["improvement"].mean(), effect_size_name="mean improvement",
                    note="could not run: the paired t test needs at least 2 participants",
                )
            )  # fmt: skip
            continue
        t = pg.ttest(part["mae_label"].to_numpy(), part["mae_corrected"].to_numpy(), paired=True).iloc[0]
        rows.append(
            result_row(
                "H1 label improvement",
                str(group),
                t["T"],
                t["dof"],
                t["p_val"],
                effect_size=part["improvement"].mean(),
                effect_size_name="mean improvement",
                n=len(part),
                note="paired t of per-participant MAE, teacher's vs corrected labels",
            )
        )
    return result_frame(rows)


TEACHER_CONDITIONS = ("dagger", "mindmeld")
"""The conditions whose rollout labels come from the teacher (oracle-DAgger's are the optimal ones)."""


def rollout_label_quality(ticks: pd.DataFrame) -> pd.DataFrame:
    """The labels' quality on the LfD rollouts themselves, per condition and iteration: ``labels`` (ticks),
    ``teacher_mae`` / ``teacher_bias`` (``a_t`` against ``o_t``: mean |a - o| and mean a - o, wheel degrees)
    and ``corrected_mae`` / ``corrected_bias`` (``a_t + d_hat_t`` against ``o_t``; NaN where nothing was
    corrected, as under DAgger). Over the rollout ticks of DAgger and MIND MELD-DAgger with an optimal label."""
    rollouts = (
        ticks[(ticks["kind"] == "rollout") & ticks["condition"].isin(TEACHER_CONDITIONS)] if len(ticks) else ticks
    )
    rollouts = (
        rollouts[np.isfinite(rollouts["label"]) & np.isfinite(rollouts["optimal"])] if len(rollouts) else rollouts
    )
    if rollouts.empty:
        raise AnalysisError("no DAgger or MIND MELD-DAgger rollout ticks with a teacher's and an optimal label")
    error = rollouts["label"] - rollouts["optimal"]
    corrected = rollouts["corrected"] - rollouts["optimal"]
    frame = pd.DataFrame(
        {
            "condition": rollouts["condition"],
            "iteration": rollouts["iteration"].astype(int),
            "teacher_abs": error.abs(),
            "teacher": error,
            "corrected_abs": corrected.abs(),
            "corrected": corrected,
        }
    )
    grouped = frame.groupby(["condition", "iteration"], sort=True)
    out = grouped.agg(
        labels=("teacher", "size"),
        teacher_mae=("teacher_abs", "mean"),
        teacher_bias=("teacher", "mean"),
        corrected_mae=("corrected_abs", "mean"),
        corrected_bias=("corrected", "mean"),
    )
    return out.reset_index()
