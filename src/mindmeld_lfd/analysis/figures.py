"""The MIND MELD paper's figures from the analysis frames: Fig. 4 (four Kaplan-Meier panels), Fig. 5
(distance per iteration), Fig. 6 (delay vs MIND MELD's advantage), the embedding space (cf. Fig. 2) and, for a
calibration study, the people in the style plane (DTW delay vs over/under). Each takes ``footer``, the report's line
on whose data the figure shows (``participant_kinds.figure_footer``), stamped under it (``figures.stamp_footer``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.analysis.results import UPPER_BOUND_NAME
from mindmeld_lfd.figures import pyplot, save_figure

COLOURS = {"mindmeld": "tab:orange", "dagger": "tab:blue", "bc": "tab:green"}
NAMES = {"mindmeld": "MIND MELD", "dagger": "DAgger", "bc": "BC"}
REFERENCE_STYLE = {"color": "grey", "linestyle": "--", "linewidth": 1.6, "label": UPPER_BOUND_NAME}
"""How oracle-DAgger, the upper bound, is drawn: a grey dashed reference curve without a band, so that it
reads as a reference beside the three conditions, not as a fourth one."""


def integer_ticks(axis) -> None:
    """Whole-number ticks on ``axis`` (an iteration or a round): a study of 1 iteration gets 0, 1, not 0.0, 0.2..."""
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))


def goal_probability_figure(
    curves: pd.DataFrame, path, reference: pd.DataFrame | None = None, footer: str | None = None
) -> Path:
    """Fig. 4a-d: probability of having reached the goal k = 1..4 times by each iteration, per condition;
    ``reference``: oracle-DAgger's curves (the same columns), drawn as the upper bound (:data:`REFERENCE_STYLE`)."""
    plt = pyplot()
    figure, axes = plt.subplots(2, 2, figsize=(9, 7), sharex=True, sharey=True)
    for ax, k in zip(axes.flat, sorted(curves["k"].unique())):
        for condition, rows in curves[curves["k"] == k].groupby("condition", sort=False):
            colour = COLOURS.get(condition)
            ax.step(
                rows["iteration"],
                rows["probability"],
                where="post",
                color=colour,
                label=NAMES.get(condition, condition),
            )
            ax.fill_between(rows["iteration"], rows["ci_low"], rows["ci_high"], step="post", color=colour, alpha=0.15)
        if reference is not None:
            rows = reference[reference["k"] == k]
            if len(rows):
                ax.step(rows["iteration"], rows["probability"], where="post", **REFERENCE_STYLE)
        ax.set_title(f"({'abcd'[k - 1] if k <= 4 else k}) goal reached {k}x")
        ax.set_ylim(-0.02, 1.02)
        integer_ticks(ax.xaxis)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("iteration (demonstrations)")
    for ax in axes[:, 0]:
        ax.set_ylabel("probability")
    axes.flat[0].legend(loc="lower right")
    figure.tight_layout()
    return save_figure(figure, path, footer=footer)


def distance_figure(
    per_iteration: pd.DataFrame, path, reference: pd.DataFrame | None = None, footer: str | None = None
) -> Path:
    """Fig. 5: mean and SD of the final distance to the goal after each iteration, per condition;
    ``reference``: oracle-DAgger's means (the same columns), drawn as the upper bound (:data:`REFERENCE_STYLE`)."""
    plt = pyplot()
    figure, ax = plt.subplots(figsize=(7, 4.5))
    for condition, rows in per_iteration.groupby("condition", sort=False):
        colour = COLOURS.get(condition)
        ax.plot(rows["iteration"], rows["mean"], marker="o", color=colour, label=NAMES.get(condition, condition))
        sd = rows["sd"].fillna(0.0)
        ax.fill_between(rows["iteration"], rows["mean"] - sd, rows["mean"] + sd, color=colour, alpha=0.15)
    if reference is not None and len(reference):
        ax.plot(reference["iteration"], reference["mean"], marker="s", markersize=4, **REFERENCE_STYLE)
    ax.set_xlabel("iteration")
    integer_ticks(ax.xaxis)
    ax.set_ylabel("final distance to the goal (m)")
    ax.grid(alpha=0.3)
    ax.legend()
    figure.tight_layout()
    return save_figure(figure, path, footer=footer)


def advantage_figure(points: pd.DataFrame, path, measure: str = "delay", footer: str | None = None) -> Path:
    """Fig. 6: a DTW measure (default delay, s) vs MIND MELD's advantage over DAgger (m), with the LS line."""
    plt = pyplot()
    figure, ax = plt.subplots(figsize=(6, 4.5))
    x, y = points[measure].to_numpy(float), points["advantage"].to_numpy(float)
    ax.scatter(x, y, color="tab:orange", edgecolor="k")
    if len(x) >= 2 and np.ptp(x) > 0:
        slope, intercept = np.polyfit(x, y, 1)
        grid = np.linspace(x.min(), x.max(), 2)
        ax.plot(grid, slope * grid + intercept, color="k", lw=1)
    ax.axhline(0, color="grey", lw=0.8)
    ax.set_xlabel("delay (s, + = delayed)" if measure == "delay" else "over/under (log gain, + = over-correcting)")
    ax.set_ylabel("MIND MELD's advantage over DAgger (m)")
    ax.grid(alpha=0.3)
    figure.tight_layout()
    return save_figure(figure, path, footer=footer)


def embedding_figure(points: pd.DataFrame, path, footer: str | None = None) -> Path:
    """The embedding space (cf. Fig. 2): first two dimensions of ``w^(p)``; colour = delay, size = over/under."""
    plt = pyplot()
    figure, ax = plt.subplots(figsize=(6.5, 5))
    x = points["w_0"].to_numpy(float)
    y = points["w_1"].to_numpy(float) if "w_1" in points else np.zeros_like(x)
    if "delay" in points and "over_under" in points:
        size = 20 + 200 * (points["over_under"] - points["over_under"].min()) / (np.ptp(points["over_under"]) or 1.0)
        scatter = ax.scatter(x, y, c=points["delay"], s=size, cmap="coolwarm", edgecolor="k")
        figure.colorbar(scatter, ax=ax, label="delay (s)")
    else:
        ax.scatter(x, y, edgecolor="k")
    ax.set_xlabel("w_0")
    ax.set_ylabel("w_1" if "w_1" in points else "")
    ax.grid(alpha=0.3)
    figure.tight_layout()
    return save_figure(figure, path, footer=footer)


def style_plane_figure(styles: pd.DataFrame, path, footer: str | None = None) -> Path:
    """The people in the style plane: DTW delay (s, x) against over/under-correction (log gain, y), each point
    named; the optimal teacher is the origin (gain 1, no delay). People with a NaN measure are not drawn."""
    plt = pyplot()
    figure, ax = plt.subplots(figsize=(6.5, 5))
    shown = styles[np.isfinite(styles["delay"].to_numpy(float)) & np.isfinite(styles["over_under"].to_numpy(float))]
    x, y = shown["delay"].to_numpy(float), shown["over_under"].to_numpy(float)
    ax.axhline(0, color="grey", lw=0.8)
    ax.axvline(0, color="grey", lw=0.8)
    ax.scatter([0.0], [0.0], marker="*", s=180, color="k", label="optimal teacher (gain 1, delay 0)", zorder=3)
    ax.scatter(x, y, color="tab:orange", edgecolor="k", s=50, label="a person", zorder=4)
    for name, xi, yi in zip(shown["participant"], x, y, strict=True):
        ax.annotate(str(name), (xi, yi), textcoords="offset points", xytext=(5, 4), fontsize=8)
    reach_x = max(0.5, float(np.abs(x).max()) * 1.2) if len(x) else 0.5
    reach_y = max(0.5, float(np.abs(y).max()) * 1.2) if len(y) else 0.5
    ax.set_xlim(-reach_x, reach_x)
    ax.set_ylim(-reach_y, reach_y)
    ax.set_xlabel("delay (s, + = delayed, - = anticipatory)")
    ax.set_ylabel("over/under (log gain, + = over-correcting)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    figure.tight_layout()
    return save_figure(figure, path, footer=footer)
