"""The tidy result frame every test of ``analysis/`` returns: one row per test, the same columns always.

Columns (lifelines/pingouin style): ``test`` (what was run), ``groups`` (what was compared,
e.g. ``mindmeld vs dagger``), ``statistic``, ``df`` (and ``df2`` for an F test), ``p``,
``p_adjusted`` (Holm over a family of pairwise tests, else equal to ``p``), ``effect_size``
with ``effect_size_name`` (``rate ratio``, ``ng2``, ``hedges g``, ``r``...), its ``ci_low`` /
``ci_high`` (95 %), ``n`` (participants, or observations where said in ``note``) and ``note``.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import AnalysisError

RESULT_COLUMNS = (
    "test",
    "groups",
    "statistic",
    "df",
    "df2",
    "p",
    "p_adjusted",
    "effect_size",
    "effect_size_name",
    "ci_low",
    "ci_high",
    "n",
    "note",
)
LFD_CONDITIONS = ("mindmeld", "dagger", "bc")
"""The agents of MIND MELD Sec. V-C, in the order the paper compares them (MIND MELD first)."""
UPPER_BOUND = "oracle"
"""oracle-DAgger (DAgger with the label oracle as the teacher): the study's upper bound, not one of the paper's
conditions. The report shows it beside them (descriptive tables, Figs. 4 and 5, ``conditions`` of the JSON) and
leaves it out of every test."""
UPPER_BOUND_NAME = "oracle-DAgger (upper bound)"


def _number(value) -> float:
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def result_row(
    test: str,
    groups: str,
    statistic=None,
    df=None,
    p=None,
    *,
    df2=None,
    p_adjusted=None,
    effect_size=None,
    effect_size_name: str = "",
    ci_low=None,
    ci_high=None,
    n=None,
    note: str = "",
) -> dict:
    """One row of a result frame; missing numbers become NaN, ``p_adjusted`` defaults to ``p``."""
    p_value = _number(p)
    return {
        "test": test,
        "groups": groups,
        "statistic": _number(statistic),
        "df": _number(df),
        "df2": _number(df2),
        "p": p_value,
        "p_adjusted": p_value if p_adjusted is None else _number(p_adjusted),
        "effect_size": _number(effect_size),
        "effect_size_name": effect_size_name,
        "ci_low": _number(ci_low),
        "ci_high": _number(ci_high),
        "n": _number(n),
        "note": note,
    }


NOT_RUN = "could not run: "
"""How a result row's ``note`` marks a test that could not run: ``[what was counted; ]could not run: REASON``."""


def not_run_reason(note) -> str | None:
    """Why a result row's test could not run (the note's ``could not run:`` part, the rest of the note after it
    in parentheses); None for a row whose test ran."""
    before, found, reason = str(note or "").partition(NOT_RUN)
    if not found:
        return None
    before = before.strip().rstrip(";").strip()
    return f"{reason.strip()} ({before})" if before else reason.strip()


MIN_SUBJECTS = 4
"""Fewest participants with every level of a repeated-measures test (:mod:`~mindmeld_lfd.analysis.repeated`):
pingouin's Shapiro-Wilk check needs more than three values. Here, with no statistics library imported, so that
a command can check a study's size against it at once."""


def result_frame(rows: list[dict]) -> pd.DataFrame:
    """The rows as a frame with :data:`RESULT_COLUMNS` in order (an empty frame keeps the columns)."""
    return pd.DataFrame(rows, columns=list(RESULT_COLUMNS))


def holm(rows: list[dict]) -> list[dict]:
    """``rows`` with ``p_adjusted`` set by Holm's step-down correction over their ``p`` (NaN kept)."""
    from statsmodels.stats.multitest import multipletests  # 2 s of imports: not for whoever only reads a constant

    p = np.array([row["p"] for row in rows], dtype=float)
    finite = np.isfinite(p)
    adjusted = np.full(p.shape, np.nan)
    if finite.any():
        adjusted[finite] = multipletests(p[finite], method="holm")[1]
    return [{**row, "p_adjusted": float(a)} for row, a in zip(rows, adjusted)]


def conditions_present(frame: pd.DataFrame, wanted=LFD_CONDITIONS) -> list[str]:
    """The LfD conditions of ``wanted`` that have rows in ``frame`` (paper order)."""
    have = set(frame["condition"].unique()) if len(frame) else set()
    return [c for c in wanted if c in have]


def require_conditions(frame: pd.DataFrame, what: str, at_least: int = 2, wanted=LFD_CONDITIONS) -> list[str]:
    """The conditions present, or :class:`AnalysisError` naming those missing when fewer than ``at_least``."""
    present = conditions_present(frame, wanted)
    if len(present) < at_least:
        missing = [c for c in wanted if c not in present]
        raise AnalysisError(
            f"{what} needs evaluations of at least {at_least} of the conditions {', '.join(wanted)}; "
            f"the store has none for {', '.join(missing)}"
        )
    return present
