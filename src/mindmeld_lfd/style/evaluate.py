"""Measured against true styles of a simulated population: do the DTW measures rank people right?

:func:`evaluate_styles` joins the measures (:func:`~mindmeld_lfd.style.participants.measure_dataset`)
with the true styles (``styles.parquet``: ``participant``, ``log_gain``, ``tau``)
and returns Spearman's rank correlations; :func:`plot_style_evaluation` draws
the two scatter plots.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

from mindmeld_lfd.errors import DatasetError


@dataclass(frozen=True)
class StyleEvaluation:
    """Spearman's rho of measured over/under vs true ``log g`` and measured delay vs true ``tau``."""

    over_under_rho: float
    delay_rho: float
    participants: int
    """People in both correlations: measured, in the true styles, with finite measures."""
    table: pd.DataFrame
    """One row per person in both the measures and the true styles: ``participant``, ``over_under``, ``delay``,
    ``log_gain``, ``tau``."""
    not_measurable: tuple[str, ...] = ()
    """People in ``table`` left out of the correlations because a measure is not finite (the measures'
    ``attrs["notes"]`` say why)."""
    not_in_styles: tuple[str, ...] = ()
    """Measured people with no row in the true styles."""


def evaluate_styles(measured: pd.DataFrame, styles: pd.DataFrame, source: str = "styles") -> StyleEvaluation:
    for column in ("participant", "log_gain", "tau"):
        if column not in styles.columns:
            raise DatasetError(
                f"{source}: missing column {column!r}; the true styles need participant, log_gain and tau"
            )
    table = measured[["participant", "over_under", "delay"]].merge(
        styles[["participant", "log_gain", "tau"]].astype({"participant": str}), on="participant", how="inner"
    )
    if len(table) < 3:
        raise DatasetError(
            f"{source}: only {len(table)} participant(s) in both the dataset and the styles; "
            f"need at least 3 to correlate"
        )
    ok = (np.isfinite(table["over_under"]) & np.isfinite(table["delay"])).to_numpy()
    if ok.sum() < 3:
        # the measures, not the true styles, are short: name the dataset they came from and who has none, and why
        notes = measured.attrs.get("notes", {})
        names = table.loc[~ok, "participant"].tolist()
        why = "; ".join(f"{name}: {notes.get(name, 'over_under or delay is NaN')}" for name in names[:10])
        raise DatasetError(
            f"{measured.attrs.get('source', 'the measured dataset')}: only {int(ok.sum())} of {len(table)} "
            f"participant(s) have finite style measures; need at least 3 to correlate; "
            f"not finite: {why}{' ...' if len(names) > 10 else ''}"
        )
    return StyleEvaluation(
        _spearman(table.loc[ok, "over_under"], table.loc[ok, "log_gain"]),
        _spearman(table.loc[ok, "delay"], table.loc[ok, "tau"]),
        int(ok.sum()),
        table,
        tuple(table.loc[~ok, "participant"]),
        tuple(sorted(set(measured["participant"]) - set(table["participant"]))),
    )


def _spearman(a: pd.Series, b: pd.Series) -> float:
    """Spearman's rho; NaN (without scipy's warning) when either side is constant, where rho is undefined."""
    if np.ptp(a.to_numpy(float)) == 0 or np.ptp(b.to_numpy(float)) == 0:
        return float("nan")
    return float(spearmanr(a, b)[0])


def plot_style_evaluation(evaluation: StyleEvaluation, path) -> Path:
    """Two scatter plots, measured against true, with the identity line; written to ``path`` (PNG)."""
    from mindmeld_lfd.figures import pyplot, save_figure

    plt = pyplot()
    table = evaluation.table
    figure, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for ax, (true, measured, rho, label) in zip(
        axes,
        [
            ("log_gain", "over_under", evaluation.over_under_rho, "over/under: log gain"),
            ("tau", "delay", evaluation.delay_rho, "delay / anticipation, s"),
        ],
    ):
        ax.scatter(table[true], table[measured], s=18, alpha=0.8)
        low = float(np.nanmin([table[true].min(), table[measured].min()]))
        high = float(np.nanmax([table[true].max(), table[measured].max()]))
        ax.plot([low, high], [low, high], color="grey", lw=1, ls="--", label="measured = true")
        ax.set_xlabel(f"true {label}")
        ax.set_ylabel(f"measured {label}")
        ax.set_title(f"Spearman rho = {rho:.3f} (n = {evaluation.participants})")
        ax.legend(loc="upper left")
    figure.tight_layout()
    return save_figure(figure, path)
